/** Reads the fields of one chunk payload (or the container) in order; reading past
 * `end` makes the stream corrupt. */
export declare class ByteReader {
    readonly bytes: Uint8Array;
    pos: number;
    readonly end: number;
    private readonly what;
    private readonly view;
    constructor(bytes: Uint8Array, start: number, end: number, what: string);
    get remaining(): number;
    private need;
    u8(): number;
    u16(): number;
    u32(): number;
    /** A u64 as a number: exact below 2^53; above, a float no smaller than 2^53
     * (every u64 field is compared with the stream's length, far below 2^53). */
    u64(): number;
    f64(): number;
    take(n: number): Uint8Array;
    /** LEB128, at most 10 bytes.  Exact below 2^53; a larger value (up to 2^70 - 1)
     * comes out rounded to float64, still above 2^53, so range checks stay exact. */
    varuint(): number;
    /** Zig-zag: `z` even gives `z >> 1`, odd gives `-((z + 1) >> 1)`. */
    svarint(): number;
}
