// Reading the fixed-size and variable-length fields of spec section 1 from a byte range.

import { CorruptStreamError } from "./errors.js";
import { TWO_32 } from "./exact.js";

/** Reads the fields of one chunk payload (or the container) in order; reading past
 * `end` makes the stream corrupt. */
export class ByteReader {
  readonly bytes: Uint8Array;
  pos: number;
  readonly end: number;
  private readonly what: string;
  private readonly view: DataView;

  constructor(bytes: Uint8Array, start: number, end: number, what: string) {
    this.bytes = bytes;
    this.pos = start;
    this.end = end;
    this.what = what;
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  }

  get remaining(): number {
    return this.end - this.pos;
  }

  private need(n: number): number {
    if (this.end - this.pos < n) throw new CorruptStreamError(`${this.what}: truncated`);
    const at = this.pos;
    this.pos += n;
    return at;
  }

  u8(): number {
    return this.bytes[this.need(1)];
  }

  u16(): number {
    return this.view.getUint16(this.need(2), true);
  }

  u32(): number {
    return this.view.getUint32(this.need(4), true);
  }

  /** A u64 as a number: exact below 2^53; above, a float no smaller than 2^53
   * (every u64 field is compared with the stream's length, far below 2^53). */
  u64(): number {
    const at = this.need(8);
    return this.view.getUint32(at, true) + this.view.getUint32(at + 4, true) * TWO_32;
  }

  f64(): number {
    return this.view.getFloat64(this.need(8), true);
  }

  take(n: number): Uint8Array {
    const at = this.need(n);
    return this.bytes.subarray(at, at + n);
  }

  /** LEB128, at most 10 bytes.  Exact below 2^53; a larger value (up to 2^70 - 1)
   * comes out rounded to float64, still above 2^53, so range checks stay exact. */
  varuint(): number {
    let value = 0;
    let scale = 1;
    for (let i = 0; i < 10; i++) {
      const b = this.u8();
      value += (b & 0x7f) * scale;
      if ((b & 0x80) === 0) return value;
      scale *= 128;
    }
    throw new CorruptStreamError(`${this.what}: varuint longer than 10 bytes`);
  }

  /** Zig-zag: `z` even gives `z >> 1`, odd gives `-((z + 1) >> 1)`. */
  svarint(): number {
    const z = this.varuint();
    return z % 2 === 0 ? z / 2 : -(z + 1) / 2;
  }
}
