// The chunk payloads of spec section 3 (CONN is section 5, in connectivity.ts).

import { ByteReader } from "./bytes.js";
import type { Chunk } from "./container.js";
import { CorruptStreamError, LimitExceededError } from "./errors.js";

const FLOAT32_MAX = 3.4028234663852886e38;
export const MAX_VERTICES = 2 ** 26;
export const MAX_FACES = 2 ** 27;
export const MAX_FRAMES = 2 ** 24;

/** HEAD (3.1): the sequence parameters. */
export interface Header {
  major: number;
  minor: number;
  vertexCount: number;
  faceCount: number;
  frameCount: number;
  /** N_s, informative: the grid is `origin + q * step`. */
  bits: number;
  origin: [number, number, number];
  step: number;
  /** Frames per second for uniform times, `null` for explicit times. */
  fps: number | null;
  /** The time of each frame in seconds (`t / fps` for uniform times). */
  times: Float64Array;
  /** The encoder's key-frame interval (informative; 0: none).  A value above 2^53
   * (the field is a varuint of up to 70 bits) is rounded to the nearest float64. */
  keyframeInterval: number;
  /** `first_frame` of each segment, from FIDX. */
  segmentStarts: number[];
}

function reader(bytes: Uint8Array, chunk: Chunk): ByteReader {
  return new ByteReader(bytes, chunk.start, chunk.end, chunk.type);
}

function endsHere(r: ByteReader, type: string): void {
  if (r.remaining !== 0) throw new CorruptStreamError(`${type}: ${r.remaining} bytes after the last field`);
}

function inRange(value: number, lo: number, hi: number, what: string): number {
  if (!(value >= lo && value <= hi)) throw new CorruptStreamError(`${what} ${value} outside ${lo} .. ${hi}`);
  return value;
}

export function parseHead(bytes: Uint8Array, chunk: Chunk, major: number, minor: number): Header {
  const r = reader(bytes, chunk);
  const vertexCount = inRange(r.varuint(), 1, MAX_VERTICES, "HEAD n_vertices");
  const faceCount = inRange(r.varuint(), 0, MAX_FACES, "HEAD n_faces");
  const frameCount = inRange(r.varuint(), 1, MAX_FRAMES, "HEAD n_frames");
  const bits = inRange(r.u8(), 6, 16, "HEAD bits");
  const origin: [number, number, number] = [r.f64(), r.f64(), r.f64()];
  if (!origin.every(Number.isFinite)) throw new CorruptStreamError("HEAD origin is not finite");
  const step = r.f64();
  const maxOrigin = Math.max(...origin.map(Math.abs));
  if (!(Number.isFinite(step) && step > 0 && maxOrigin + 2 ** 30 * step <= FLOAT32_MAX)) {
    throw new CorruptStreamError(`HEAD step ${step} is not finite and positive with the grid inside float32`);
  }
  const timeMode = r.u8();
  // Uniform times are filled in by `uniformTimes` once the limits are checked.
  let times = new Float64Array(0);
  let fps: number | null = null;
  if (timeMode === 0) {
    fps = r.f64();
    if (!(Number.isFinite(fps) && fps > 0)) throw new CorruptStreamError(`HEAD fps ${fps} is not finite and positive`);
  } else if (timeMode === 1) {
    if (r.remaining < 8 * frameCount) throw new CorruptStreamError("HEAD: truncated");
    times = new Float64Array(frameCount);
    for (let t = 0; t < frameCount; t++) {
      times[t] = r.f64();
      if (!Number.isFinite(times[t])) throw new CorruptStreamError("HEAD frame time is not finite");
      if (t > 0 && !(times[t] > times[t - 1])) throw new CorruptStreamError("HEAD frame times are not strictly increasing");
    }
  } else {
    throw new CorruptStreamError(`HEAD time_mode ${timeMode} (0 or 1)`);
  }
  const keyframeInterval = r.varuint();
  endsHere(r, "HEAD");
  return {
    major, minor, vertexCount, faceCount, frameCount, bits, origin, step, fps, times,
    keyframeInterval, segmentStarts: [],
  };
}

/** The times `t / fps` of a uniform-time header, allocated only after section 12's
 * limits have been checked (HEAD may announce 2^24 frames). */
export function uniformTimes(header: Header): void {
  if (header.fps === null) return;
  header.times = new Float64Array(header.frameCount);
  for (let t = 0; t < header.frameCount; t++) header.times[t] = t / header.fps;
}

/** FIDX (3.4): the first frame of each segment. */
export function parseFidx(bytes: Uint8Array, chunk: Chunk, frameCount: number): number[] {
  const r = reader(bytes, chunk);
  const count = inRange(r.varuint(), 1, frameCount, "FIDX n_segments");
  const starts: number[] = [];
  for (let s = 0; s < count; s++) {
    const first = r.varuint();
    if (s === 0 ? first !== 0 : !(first > starts[s - 1] && first < frameCount)) {
      throw new CorruptStreamError(`FIDX first_frame ${first} of segment ${s} out of order or range`);
    }
    starts.push(first);
  }
  endsHere(r, "FIDX");
  return starts;
}

/** PRED (3.3): the first-stage weights of each pattern key `k * 2^28 + mask`. */
export interface WeightTable {
  weightBits: number;
  /** Weights by pattern key; a key is at most 8 * 2^28 + 2^28 - 1, past 2^31, so keys
   * are built with multiplication, not `<<`. */
  weights: Map<number, Int32Array>;
}

export function patternKey(k: number, mask: number): number {
  return k * 2 ** 28 + mask;
}

export function parsePred(bytes: Uint8Array, chunk: Chunk, vertexCount: number): WeightTable {
  const r = reader(bytes, chunk);
  const weightBits = r.u8();
  if (weightBits !== 12) throw new CorruptStreamError(`PRED weight_bits ${weightBits} (1.0 requires 12)`);
  const count = inRange(r.varuint(), 0, vertexCount, "PRED n_patterns");
  const weights = new Map<number, Int32Array>();
  let previousKey = -1;
  for (let i = 0; i < count; i++) {
    const k = inRange(r.varuint(), 1, 8, "PRED k");
    const mask = inRange(r.varuint(), 0, 2 ** ((k * (k - 1)) / 2) - 1, "PRED mask");
    const key = patternKey(k, mask);
    if (key <= previousKey) throw new CorruptStreamError("PRED keys are not strictly increasing");
    previousKey = key;
    const w = new Int32Array(k);
    for (let n = 0; n < k; n++) w[n] = inRange(r.svarint(), -(2 ** 15 - 1), 2 ** 15 - 1, "PRED weight");
    weights.set(key, w);
  }
  endsHere(r, "PRED");
  return { weightBits, weights };
}

/** META (3.5): the sequence name and its sub-meshes. */
export interface Submesh {
  name: string;
  mesh_name: string;
  primitive: number;
  vertex_start: number;
  vertex_count: number;
  face_start: number;
  face_count: number;
}

export interface Meta {
  name: string;
  submeshes: Submesh[];
}

const SUBMESH_KEYS = new Set(["name", "mesh_name", "primitive", "vertex_start", "vertex_count", "face_start", "face_count"]);

function isPlainObject(x: unknown): x is Record<string, unknown> {
  return typeof x === "object" && x !== null && !Array.isArray(x);
}

/** Arrays and objects may nest at most this deep in META (the top-level object is depth 1). */
export const MAX_META_DEPTH = 64;

/** The deepest nesting of `[` and `{` outside strings in JSON text `bytes[start, end)`.
 * Works on the UTF-8 bytes: multi-byte sequences never contain ASCII bytes. */
function jsonDepth(bytes: Uint8Array, start: number, end: number): number {
  let depth = 0, deepest = 0, inString = false;
  for (let i = start; i < end; i++) {
    const c = bytes[i];
    if (inString) {
      if (c === 0x5c) i += 1; // backslash: the next byte is escaped
      else if (c === 0x22) inString = false;
    } else if (c === 0x22) {
      inString = true;
    } else if (c === 0x5b || c === 0x7b) {
      deepest = Math.max(deepest, ++depth);
    } else if (c === 0x5d || c === 0x7d) {
      depth -= 1;
    }
  }
  return deepest;
}

export function parseMeta(bytes: Uint8Array, chunk: Chunk, vertexCount: number, faceCount: number): Meta {
  if (jsonDepth(bytes, chunk.start, chunk.end) > MAX_META_DEPTH) {
    throw new LimitExceededError(`META nests arrays and objects deeper than ${MAX_META_DEPTH}`);
  }
  let json: unknown;
  try {
    // ignoreBOM keeps a leading U+FEFF in the text, where JSON.parse refuses it.
    json = JSON.parse(new TextDecoder("utf-8", { fatal: true, ignoreBOM: true }).decode(bytes.subarray(chunk.start, chunk.end)));
  } catch {
    throw new CorruptStreamError("META is not UTF-8 JSON");
  }
  if (!isPlainObject(json)) throw new CorruptStreamError("META is not a JSON object");
  const name = json.name ?? "";
  if (typeof name !== "string") throw new CorruptStreamError("META name is not a string");
  const list = json.submeshes ?? [];
  if (!Array.isArray(list)) throw new CorruptStreamError("META submeshes is not a list");
  const count = (x: unknown, what: string): number => {
    if (typeof x !== "number" || !Number.isInteger(x) || x < 0) throw new CorruptStreamError(`META ${what} is not a non-negative integer`);
    return x;
  };
  const submeshes = list.map((s: unknown): Submesh => {
    if (!isPlainObject(s)) throw new CorruptStreamError("META sub-mesh is not an object");
    for (const key of Object.keys(s)) if (!SUBMESH_KEYS.has(key)) throw new CorruptStreamError(`META sub-mesh key ${JSON.stringify(key)}`);
    const primitive = s.primitive ?? 0;
    const meshName = s.mesh_name ?? "";
    if (typeof s.name !== "string" || typeof meshName !== "string") throw new CorruptStreamError("META sub-mesh name is not a string");
    if (typeof primitive !== "number" || !Number.isInteger(primitive)) throw new CorruptStreamError("META sub-mesh primitive is not an integer");
    const sub: Submesh = {
      name: s.name, mesh_name: meshName, primitive,
      vertex_start: count(s.vertex_start, "vertex_start"), vertex_count: count(s.vertex_count, "vertex_count"),
      face_start: count(s.face_start, "face_start"), face_count: count(s.face_count, "face_count"),
    };
    if (sub.vertex_start + sub.vertex_count > vertexCount || sub.face_start + sub.face_count > faceCount) {
      throw new CorruptStreamError("META sub-mesh range outside the sequence");
    }
    return sub;
  });
  return { name, submeshes };
}

/** TOOL (14.1): R, the most frames back an inter frame's base may lie. */
export function parseTool(bytes: Uint8Array, chunk: Chunk): number {
  const r = reader(bytes, chunk);
  const references = inRange(r.varuint(), 2, 255, "TOOL references");
  endsHere(r, "TOOL");
  return references;
}

/** RESC (16.1): its payload is empty. */
export function parseResc(chunk: Chunk): void {
  if (chunk.end !== chunk.start) throw new CorruptStreamError(`RESC payload of ${chunk.end - chunk.start} bytes, must be empty`);
}

/** Base kinds of section 14.3, and 17.2's low-rank base. */
export const BASE_PREVIOUS = 0, BASE_REFERENCE = 1, BASE_EXTRAPOLATION = 2, BASE_LOW_RANK = 3;

/** SHAP (17.1) before its range-coded string: K, F, G and the weights `w[t * K + k]`. */
export interface ShapeHeader {
  shapeCount: number;
  shapeBits: number;
  weightBits: number;
  weights: Float64Array;
  codedStart: number;
  codedEnd: number;
}

export function parseShapeHeader(bytes: Uint8Array, chunk: Chunk, frameCount: number): ShapeHeader {
  const r = reader(bytes, chunk);
  const K = inRange(r.varuint(), 1, 16, "SHAP n_shapes");
  const shapeBits = inRange(r.u8(), 0, 8, "SHAP shape_bits");
  const weightBits = inRange(r.u8(), 0, 16, "SHAP weight_bits");
  const weights = new Float64Array(frameCount * K);
  for (let t = 0; t < frameCount; t++) {
    for (let k = 0; k < K; k++) {
      const d = inRange(r.svarint(), -(2 ** 18), 2 ** 18, `SHAP frame ${t} weight difference`);
      const before = t >= 1 ? weights[(t - 1) * K + k] : 0, before2 = t >= 2 ? weights[(t - 2) * K + k] : 0;
      weights[t * K + k] = inRange(d + 2 * before - before2, -(2 ** 16), 2 ** 16, `SHAP frame ${t} weight`);
    }
  }
  return { shapeCount: K, shapeBits, weightBits, weights, codedStart: r.pos, codedEnd: chunk.end };
}

/** The fields of a SEGM payload before its range-coded data (3.6, and 14.2 with TOOL). */
export interface SegmentHeader {
  firstFrame: number;
  frameCount: number;
  /** The error-prediction mode of each inter frame (0, 1 or 2). */
  modes: Uint8Array;
  /** The base kind of each inter frame (14.2; all BASE_PREVIOUS without TOOL). */
  bases: Uint8Array;
  /** How many frames back each inter frame's base lies (1 for BASE_PREVIOUS and
   * BASE_EXTRAPOLATION, whose base 2 Q_1 - Q_2 starts from the previous frame). */
  distances: Uint8Array;
  /** The first stage of each inter frame (15.1: 0 linear, 1 rotation, 2 adaptive). */
  stages: Uint8Array;
  /** Where the range-coded string starts in the stream. */
  codedStart: number;
  codedEnd: number;
}

/** `references` is TOOL's R, or null for a stream without TOOL (1.0 mode bytes);
 * `lowRank`: the stream has SHAP (base kind 3 allowed, 17.2); `rotation`: the stream
 * holds ROTN (bits 4-5 of each mode byte, section 15.1). */
export function parseSegmentHeader(bytes: Uint8Array, chunk: Chunk, firstFrame: number, frameCount: number, index: number,
  references: number | null, lowRank = false, rotation = false): SegmentHeader {
  const r = reader(bytes, chunk);
  const first = r.varuint();
  if (first !== firstFrame) throw new CorruptStreamError(`SEGM ${index} first_frame ${first}, FIDX says ${firstFrame}`);
  const count = r.varuint();
  if (count !== frameCount) throw new CorruptStreamError(`SEGM ${index} frame_count ${count}, FIDX says ${frameCount}`);
  const bases = new Uint8Array(frameCount - 1);
  const distances = new Uint8Array(frameCount - 1).fill(1);
  const stages = new Uint8Array(frameCount - 1);
  if (references === null) {
    const modes = r.take(frameCount - 1);
    for (const mode of modes) if (mode > 2) throw new CorruptStreamError(`SEGM ${index} error-prediction mode ${mode}`);
    return { firstFrame, frameCount, modes, bases, distances, stages, codedStart: r.pos, codedEnd: chunk.end };
  }
  const modes = new Uint8Array(frameCount - 1);
  for (let i = 1; i < frameCount; i++) {
    const byte = r.u8();
    const mode = byte & 3, base = (byte >> 2) & 3, stage = rotation ? (byte >> 4) & 3 : 0;
    if (byte >> (rotation ? 6 : 4) !== 0 || mode === 3 || (base === BASE_LOW_RANK && !lowRank) || stage === 3) {
      throw new CorruptStreamError(`SEGM ${index} frame ${i}: mode byte ${byte}`);
    }
    if (stage !== 0 && (base !== BASE_PREVIOUS || i < 2)) {
      throw new CorruptStreamError(`SEGM ${index} frame ${i}: a rotation first stage needs the previous frame as base and two decoded frames`);
    }
    stages[i - 1] = stage;
    modes[i - 1] = mode;
    bases[i - 1] = base;
    if (base === BASE_REFERENCE) {
      distances[i - 1] = inRange(r.u8(), 2, Math.min(references, i), `SEGM ${index} frame ${i} reference distance`);
    } else if (base === BASE_EXTRAPOLATION && i < 2) {
      throw new CorruptStreamError(`SEGM ${index} frame ${i}: extrapolation needs two decoded frames`);
    }
  }
  return { firstFrame, frameCount, modes, bases, distances, stages, codedStart: r.pos, codedEnd: chunk.end };
}
