// Building test streams: an independent bit-at-a-time CRC-32 and the container layout
// of spec section 2, written from the spec for the tests (not the decoder's code).
const ascii = (s) => Uint8Array.from(s, (c) => c.charCodeAt(0));

// Independent bit-at-a-time CRC-32 (no table), for building test streams.
export function crcBitwise(data) {
  let c = 0xffffffff;
  for (const b of data) {
    c ^= b;
    for (let k = 0; k < 8; k++) c = c & 1 ? (c >>> 1) ^ 0xedb88320 : c >>> 1;
  }
  return (c ^ 0xffffffff) >>> 0;
}

const MAGIC = [0x89, 0x4d, 0x53, 0x51, 0x0d, 0x0a, 0x1a, 0x0a];
const le = (n, width) => Array.from({ length: width }, (_, i) => Math.floor(n / 256 ** i) % 256);

/** A container with the given chunks [{type, flags, payload}] laid out as section 2 says. */
export function container(chunks, { major = 1, minor = 0, count = chunks.length, tweak = (t) => t } = {}) {
  let offset = 8 + 8 + 28 * chunks.length + 4;
  const table = [...MAGIC, major, minor, 0, 0, ...le(count, 4)];
  for (const { type, flags = 1, payload } of chunks) {
    table.push(...ascii(type), ...le(flags, 4), ...le(offset, 8), ...le(payload.length, 8), ...le(crcBitwise(payload), 4));
    offset += payload.length;
  }
  const head = tweak(table);
  return Uint8Array.from([...head, ...le(crcBitwise(head), 4), ...chunks.flatMap((c) => [...c.payload])]);
}


/** The chunks of a well-formed stream, as [{type, flags, payload}] (CRCs not checked). */
export function chunksOf(data) {
  const view = new DataView(data.buffer, data.byteOffset, data.byteLength);
  const count = view.getUint32(12, true);
  return Array.from({ length: count }, (_, i) => {
    const at = 16 + 28 * i;
    const offset = view.getUint32(at + 8, true), length = view.getUint32(at + 16, true);
    return { type: String.fromCharCode(...data.subarray(at, at + 4)), flags: view.getUint32(at + 4, true),
      payload: data.slice(offset, offset + length) };
  });
}

/** A range *encoder* written here from the decoder's rules of spec section 7 (the
 * carry-propagating low, cache and cache size of LZMA's encoder; 12-bit probabilities,
 * the decoder's 4-byte init), to make test payloads: adaptive decisions and direct bits. */
export class RangeEncoder {
  constructor() {
    this.out = [];
    this.low = 0;
    this.range = 0xffffffff;
    this.cache = 0;
    this.cacheSize = 1;
  }

  shiftLow() {
    if (this.low < 0xff000000 || this.low >= 2 ** 32) {
      const carry = this.low >= 2 ** 32 ? 1 : 0;
      let temp = this.cache;
      do { this.out.push((temp + carry) & 0xff); temp = 0xff; } while (--this.cacheSize !== 0);
      this.cache = Math.floor(this.low / 2 ** 24) & 0xff;
    }
    this.cacheSize++;
    this.low = (this.low % 2 ** 24) * 256;
  }

  normalise() {
    while (this.range < 2 ** 24) { this.range *= 256; this.shiftLow(); }
  }

  /** One adaptive decision `bit` with probability `probs[i]` (of a 0, in 1/4096). */
  bit(probs, i, bit) {
    const p = probs[i];
    const bound = Math.floor(this.range / 4096) * p;
    if (bit === 0) {
      this.range = bound;
      probs[i] = p + ((4096 - p) >> 5);
    } else {
      this.low += bound;
      this.range -= bound;
      probs[i] = p - (p >> 5);
    }
    this.normalise();
  }

  /** `width` equiprobable bits of `value`, most significant first. */
  direct(value, width) {
    for (let i = width - 1; i >= 0; i--) {
      this.range = Math.floor(this.range / 2);
      if (Math.floor(value / 2 ** i) % 2 === 1) this.low += this.range;
      this.normalise();
    }
  }

  finish() {
    for (let i = 0; i < 5; i++) this.shiftLow();
    return Uint8Array.from(this.out.slice(1)); // LZMA's first output byte is always 0
  }
}
