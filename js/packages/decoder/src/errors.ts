/** The kinds of error of spec section 12 (which kind is reported is informative,
 * except the walk budget of section 5.8, which is a `limit`). */
export type ErrorKind = "not-a-stream" | "unsupported" | "corrupt" | "limit";

/** Base class of every error the decoder raises for a stream it refuses. */
export class MeshseqError extends Error {
  readonly kind: ErrorKind;
  constructor(kind: ErrorKind, message: string) {
    super(message);
    this.kind = kind;
    this.name = new.target.name;
  }
}

/** The bytes are not a meshseq stream (wrong magic, or empty). */
export class NotAStreamError extends MeshseqError {
  constructor(message: string) { super("not-a-stream", message); }
}

/** A major version or a REQUIRED chunk this decoder does not implement. */
export class UnsupportedError extends MeshseqError {
  constructor(message: string) { super("unsupported", message); }
}

/** The stream violates the specification (CRC, truncation, a field out of range, ...). */
export class CorruptStreamError extends MeshseqError {
  constructor(message: string) { super("corrupt", message); }
}

/** The stream announces more than the limits of spec section 12 allow. */
export class LimitExceededError extends MeshseqError {
  constructor(message: string) { super("limit", message); }
}
