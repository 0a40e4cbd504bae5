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
