/** A table of adaptive probabilities, every entry starting at 2048. */
export declare function probabilities(size: number): Uint16Array;
/** Section 16.2's two-rate variables `(a, b, n)`, every one starting at `(32768, 32768, 0)`. */
export interface TwoRateTable {
    a: Uint16Array;
    b: Uint16Array;
    n: Uint8Array;
}
export declare function twoRateTable(size: number): TwoRateTable;
export declare class RangeDecoder {
    private readonly bytes;
    private pos;
    private readonly end;
    private readonly what;
    private range;
    private code;
    /** `init()` on `bytes[start, end)`. */
    constructor(bytes: Uint8Array, start: number, end: number, what: string);
    private byte;
    /** `normalise()`: while range < 2^24 (unsigned), shift in a byte. */
    private normalise;
    /** `decode_bit(p)` with `p = probs[i]`, updated in place. */
    bit(probs: Uint16Array, i: number): number;
    /** Section 16.2's `decode_bit2(v)` with `v = table[i]`, updated in place. */
    bit2(table: TwoRateTable, i: number): number;
    /** `decode_direct(n)`: `n` equiprobable bits, most significant first.  The value is
     * built by doubling in float64, exact for the up to 45 bits the spec reads at once. */
    direct(n: number): number;
}
