// The container of spec section 2 and the chunk set of section 3.

import { ByteReader } from "./bytes.js";
import { crc32 } from "./crc32.js";
import { CorruptStreamError, LimitExceededError, NotAStreamError, UnsupportedError } from "./errors.js";

export const MAGIC = [0x89, 0x4d, 0x53, 0x51, 0x0d, 0x0a, 0x1a, 0x0a];
export const MAX_CHUNKS = 2 ** 20;
const TABLE_ENTRY_BYTES = 28;
const REQUIRED = 1;
const KNOWN_TYPES = new Set(["HEAD", "CONN", "PRED", "FIDX", "TOOL", "RESC", "SHAP", "ROTN", "META", "SEGM"]);

/** One chunk's payload: `bytes.subarray(start, end)` of the stream. */
export interface Chunk {
  type: string;
  start: number;
  end: number;
}

export interface Container {
  major: number;
  minor: number;
  head: Chunk;
  conn: Chunk;
  pred: Chunk;
  fidx: Chunk;
  /** TOOL (section 14.1, version 1.1), if present. */
  tool: Chunk | null;
  /** RESC (section 16.1, version 1.2), if present. */
  resc: Chunk | null;
  /** SHAP (section 17.1, version 1.2), if present. */
  shap: Chunk | null;
  /** ROTN (section 15.1, version 1.2), if present. */
  rotn: Chunk | null;
  meta: Chunk | null;
  /** The SEGM chunks in table order, which is frame order. */
  segments: Chunk[];
}

/** Parses and checks the container: magic, version, table, CRCs, payload layout and
 * the chunk set of section 3.  Unknown optional chunks are skipped. */
export function parseContainer(bytes: Uint8Array): Container {
  if (bytes.length === 0) throw new NotAStreamError("empty input: not a meshseq stream");
  for (let i = 0; i < MAGIC.length; i++) {
    if (i >= bytes.length) throw new CorruptStreamError("stream truncated inside the magic");
    if (bytes[i] !== MAGIC[i]) throw new NotAStreamError("not a meshseq stream (bad magic)");
  }
  const r = new ByteReader(bytes, MAGIC.length, bytes.length, "container");
  const major = r.u8();
  const minor = r.u8();
  if (major !== 1) throw new UnsupportedError(`unsupported major version ${major} (this decoder implements 1)`);
  r.u16(); // flags: reserved, ignored
  const count = r.u32();
  if (count === 0) throw new CorruptStreamError("chunk_count is 0");
  if (count > MAX_CHUNKS) throw new LimitExceededError(`chunk_count ${count} exceeds 2^20`);
  if (r.remaining < count * TABLE_ENTRY_BYTES + 4) throw new CorruptStreamError("stream truncated inside the chunk table");
  const entries: { type: string; flags: number; offset: number; length: number; crc: number }[] = [];
  for (let i = 0; i < count; i++) {
    const type = String.fromCharCode(...r.take(4));
    entries.push({ type, flags: r.u32(), offset: r.u64(), length: r.u64(), crc: r.u32() });
  }
  const tableEnd = r.pos;
  if (r.u32() !== crc32(bytes, 0, tableEnd)) throw new CorruptStreamError("chunk table CRC mismatch");
  let expected = r.pos;
  for (const e of entries) {
    if (e.offset !== expected) throw new CorruptStreamError(`${e.type} payload does not start where the previous one ends`);
    if (e.length > bytes.length - expected) throw new CorruptStreamError(`${e.type} payload extends past the end of the stream`);
    expected += e.length;
  }
  if (expected !== bytes.length) throw new CorruptStreamError("bytes after the last payload");
  for (const e of entries) {
    if (crc32(bytes, e.offset, e.offset + e.length) !== e.crc) throw new CorruptStreamError(`${e.type} payload CRC mismatch`);
  }
  const known: Record<string, Chunk[]> = { HEAD: [], CONN: [], PRED: [], FIDX: [], TOOL: [], RESC: [], SHAP: [], ROTN: [], META: [], SEGM: [] };
  for (const e of entries) {
    if (KNOWN_TYPES.has(e.type)) known[e.type].push({ type: e.type, start: e.offset, end: e.offset + e.length });
    else if (e.flags & REQUIRED) throw new UnsupportedError(`unknown required chunk ${JSON.stringify(e.type)}`);
  }
  for (const type of ["HEAD", "CONN", "PRED", "FIDX"]) {
    if (known[type].length !== 1) throw new CorruptStreamError(`${known[type].length} ${type} chunks (exactly one required)`);
  }
  for (const type of ["TOOL", "RESC", "SHAP", "ROTN", "META"]) {
    if (known[type].length > 1) throw new CorruptStreamError(`${known[type].length} ${type} chunks (at most one allowed)`);
  }
  return {
    major, minor,
    head: known.HEAD[0], conn: known.CONN[0], pred: known.PRED[0], fidx: known.FIDX[0],
    tool: known.TOOL[0] ?? null, resc: known.RESC[0] ?? null, shap: known.SHAP[0] ?? null, rotn: known.ROTN[0] ?? null,
    meta: known.META[0] ?? null,
    segments: known.SEGM,
  };
}
