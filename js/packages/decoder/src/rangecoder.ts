// The adaptive binary range decoder of spec section 7.  `range` and `code` are
// unsigned 32-bit values held as their int32 bit patterns, so that V8 keeps them in
// registers as small integers: `>>> 12` and `>>> 1` read them as unsigned (`range`
// may be 0xFFFFFFFF, where a signed `>> 12` would be negative), `Math.imul` gives
// `bound = (range >>> 12) * p` (below 2^32) as a bit pattern, `<< 8` and `- bound`
// wrap mod 2^32 as the spec's `mod 2^32` says, and unsigned comparisons flip the sign
// bit of both sides (`x ^ 0x80000000`), which maps unsigned order onto signed order.

import { CorruptStreamError } from "./errors.js";

const SIGN_BIT = 0x80000000 | 0;

/** A table of adaptive probabilities, every entry starting at 2048. */
export function probabilities(size: number): Uint16Array {
  return new Uint16Array(size).fill(2048);
}

/** Section 16.2's two-rate variables `(a, b, n)`, every one starting at `(32768, 32768, 0)`. */
export interface TwoRateTable {
  a: Uint16Array;
  b: Uint16Array;
  n: Uint8Array;
}

export function twoRateTable(size: number): TwoRateTable {
  return { a: new Uint16Array(size).fill(32768), b: new Uint16Array(size).fill(32768), n: new Uint8Array(size) };
}

export class RangeDecoder {
  private readonly bytes: Uint8Array;
  private pos: number;
  private readonly end: number;
  private readonly what: string;
  private range = -1; // 0xFFFFFFFF
  private code = 0;

  /** `init()` on `bytes[start, end)`. */
  constructor(bytes: Uint8Array, start: number, end: number, what: string) {
    this.bytes = bytes;
    this.pos = start;
    this.end = end;
    this.what = what;
    for (let i = 0; i < 4; i++) this.code = (this.code << 8) | this.byte();
  }

  private byte(): number {
    if (this.pos >= this.end) throw new CorruptStreamError(`${this.what}: range-coded data ends early`);
    return this.bytes[this.pos++];
  }

  /** `normalise()`: while range < 2^24 (unsigned), shift in a byte. */
  private normalise(): void {
    while (this.range >>> 0 < 0x1000000) {
      this.range <<= 8;
      this.code = (this.code << 8) | this.byte();
    }
  }

  /** `decode_bit(p)` with `p = probs[i]`, updated in place. */
  bit(probs: Uint16Array, i: number): number {
    const p = probs[i];
    const bound = Math.imul(this.range >>> 12, p);
    let bit: number;
    if ((this.code ^ SIGN_BIT) < (bound ^ SIGN_BIT)) {
      this.range = bound;
      probs[i] = p + ((4096 - p) >>> 5);
      bit = 0;
    } else {
      this.code = (this.code - bound) | 0;
      this.range = (this.range - bound) | 0;
      probs[i] = p - (p >>> 5);
      bit = 1;
    }
    if (this.range >>> 0 < 0x1000000) this.normalise();
    return bit;
  }

  /** Section 16.2's `decode_bit2(v)` with `v = table[i]`, updated in place. */
  bit2(table: TwoRateTable, i: number): number {
    const a = table.a[i], b = table.b[i], n = table.n[i];
    const bound = Math.imul(this.range >>> 12, (a + b) >> 5);
    const fast = n < 3 ? n + 1 : 4, slow = n + 1; // n <= 6
    let bit: number;
    if ((this.code ^ SIGN_BIT) < (bound ^ SIGN_BIT)) {
      this.range = bound;
      table.a[i] = a + ((65536 - a) >> fast);
      table.b[i] = b + ((65536 - b) >> slow);
      bit = 0;
    } else {
      this.code = (this.code - bound) | 0;
      this.range = (this.range - bound) | 0;
      table.a[i] = a - (a >> fast);
      table.b[i] = b - (b >> slow);
      bit = 1;
    }
    if (n < 6) table.n[i] = n + 1;
    if (this.range >>> 0 < 0x1000000) this.normalise();
    return bit;
  }

  /** `decode_direct(n)`: `n` equiprobable bits, most significant first.  The value is
   * built by doubling in float64, exact for the up to 45 bits the spec reads at once. */
  direct(n: number): number {
    let v = 0;
    for (let i = 0; i < n; i++) {
      this.range >>>= 1; // below 2^31 now: the same value signed and unsigned
      let b = 0;
      if ((this.code ^ SIGN_BIT) >= (this.range ^ SIGN_BIT)) {
        this.code = (this.code - this.range) | 0;
        b = 1;
      }
      v = v * 2 + b;
      if (this.range < 0x1000000) this.normalise();
    }
    return v;
  }
}
