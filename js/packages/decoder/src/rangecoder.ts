// The adaptive binary range decoder of spec section 7 (LZMA's).  `range` and `code`
// are unsigned 32-bit values held in numbers; the only shifts are `>>> 12` and
// `>>> 1` of `range` (unsigned, so 0xFFFFFFFF stays positive) and the normalising
// `<< 8` of values below 2^24, taken mod 2^32 by `>>> 0`.

import { CorruptStreamError } from "./errors.js";

/** A table of adaptive probabilities, every entry starting at 2048. */
export function probabilities(size: number): Uint16Array {
  return new Uint16Array(size).fill(2048);
}

export class RangeDecoder {
  private readonly bytes: Uint8Array;
  private pos: number;
  private readonly end: number;
  private readonly what: string;
  private range = 0xffffffff;
  private code = 0;

  /** `init()` on `bytes[start, end)`. */
  constructor(bytes: Uint8Array, start: number, end: number, what: string) {
    this.bytes = bytes;
    this.pos = start;
    this.end = end;
    this.what = what;
    for (let i = 0; i < 4; i++) this.code = ((this.code << 8) | this.byte()) >>> 0;
  }

  private byte(): number {
    if (this.pos >= this.end) throw new CorruptStreamError(`${this.what}: range-coded data ends early`);
    return this.bytes[this.pos++];
  }

  /** `decode_bit(p)` with `p = probs[i]`, updated in place. */
  bit(probs: Uint16Array, i: number): number {
    const p = probs[i];
    const bound = (this.range >>> 12) * p;
    let bit: number;
    if (this.code < bound) {
      this.range = bound;
      probs[i] = p + ((4096 - p) >>> 5);
      bit = 0;
    } else {
      this.code -= bound;
      this.range -= bound;
      probs[i] = p - (p >>> 5);
      bit = 1;
    }
    while (this.range < 0x1000000) {
      this.range = (this.range << 8) >>> 0;
      this.code = ((this.code << 8) | this.byte()) >>> 0;
    }
    return bit;
  }

  /** `decode_direct(n)`: `n` equiprobable bits, most significant first.  The value is
   * built by doubling in float64, exact for the up to 45 bits the spec reads at once. */
  direct(n: number): number {
    let v = 0;
    for (let i = 0; i < n; i++) {
      this.range >>>= 1;
      let b = 0;
      if (this.code >= this.range) {
        this.code -= this.range;
        b = 1;
      }
      v = v * 2 + b;
      while (this.range < 0x1000000) {
        this.range = (this.range << 8) >>> 0;
        this.code = ((this.code << 8) | this.byte()) >>> 0;
      }
    }
    return v;
  }
}
