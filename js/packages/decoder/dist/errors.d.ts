/** The kinds of error of spec section 12 (which kind is reported is informative,
 * except the walk budget of section 5.8, which is a `limit`). */
export type ErrorKind = "not-a-stream" | "unsupported" | "corrupt" | "limit";
/** Base class of every error the decoder raises for a stream it refuses. */
export declare class MeshseqError extends Error {
    readonly kind: ErrorKind;
    constructor(kind: ErrorKind, message: string);
}
/** The bytes are not a meshseq stream (wrong magic, or empty). */
export declare class NotAStreamError extends MeshseqError {
    constructor(message: string);
}
/** A major version or a REQUIRED chunk this decoder does not implement. */
export declare class UnsupportedError extends MeshseqError {
    constructor(message: string);
}
/** The stream violates the specification (CRC, truncation, a field out of range, ...). */
export declare class CorruptStreamError extends MeshseqError {
    constructor(message: string);
}
/** The stream announces more than the limits of spec section 12 allow. */
export declare class LimitExceededError extends MeshseqError {
    constructor(message: string);
}
