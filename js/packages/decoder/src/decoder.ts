// The decoding process of spec section 11, whole-stream and frame by frame.

import { type Header, type Meta, parseFidx, parseHead, parseMeta, parsePred, parseResc, parseSegmentHeader, parseShapeHeader, parseTool, uniformTimes, type WeightTable } from "./chunks.js";
import { decodeConnectivity } from "./connectivity.js";
import { type Chunk, parseContainer } from "./container.js";
import { CorruptStreamError, LimitExceededError } from "./errors.js";
import { decodeLowRank, type LowRank, resolveWeights, SegmentDecoder } from "./segment.js";
import { deriveTopology, type Topology } from "./topology.js";

/** Bytes of stream per vertex-frame and per face at least (section 12). */
const EXPANSION = 4096;

/** Section 12's limits that HEAD, FIDX and the chunk lengths decide. */
function checkLimits(header: Header, streamLength: number, conn: Chunk, segments: Chunk[]): void {
  const { vertexCount: V, faceCount: F, frameCount: T, segmentStarts } = header;
  if (F > EXPANSION * (conn.end - conn.start + 64)) throw new LimitExceededError(`${F} faces: more than 4096 x (CONN length + 64)`);
  if (V * T > EXPANSION * streamLength) throw new LimitExceededError(`${V} x ${T} vertex-frames: more than 4096 x the stream length`);
  segments.forEach((chunk, s) => {
    const frames = (segmentStarts[s + 1] ?? T) - segmentStarts[s];
    if (V * frames > EXPANSION * (chunk.end - chunk.start + 64)) {
      throw new LimitExceededError(`segment ${s}: ${V} x ${frames} vertex-frames, more than 4096 x (SEGM length + 64)`);
    }
  });
}

/** Frame-by-frame access to a stream: everything but the segments is decoded when the
 * stream is opened; a frame costs the frames before it in its segment, and sequential
 * frames cost one frame each.  Memory: O(V + F), whatever the frame count. */
export class StreamDecoder {
  readonly header: Header;
  readonly meta: Meta | null;
  /** The faces in output order (section 5.7), `a, b, c` each. */
  readonly faces: Uint32Array;
  /** `order[rank]`: the index of the vertex of that coding rank. */
  readonly order: Int32Array;
  private readonly bytes: Uint8Array;
  private readonly segmentChunks: Chunk[];
  private readonly topology: Topology;
  private readonly weightTable: WeightTable;
  /** TOOL's R (section 14.1), or null for a stream without TOOL. */
  readonly references: number | null;
  /** Whether the stream holds ROTN (section 15.1): mode bits 4-5 give the first stage. */
  readonly rotation: boolean;
  /** Whether the residuals use section 16's adaptive coding (the stream holds RESC). */
  readonly adaptiveCoding: boolean;
  /** SHAP's mean and shapes (section 17), or null for a stream without SHAP. */
  private readonly lowRank: LowRank | null;
  /** W(j) of every rank, aligned with the neighbour lists (empty without inter frames). */
  private readonly weights: Int32Array;
  private segment: SegmentDecoder | null = null;
  private segmentIndex = -1;

  constructor(bytes: Uint8Array) {
    const container = parseContainer(bytes);
    const header = parseHead(bytes, container.head, container.major, container.minor);
    header.segmentStarts = parseFidx(bytes, container.fidx, header.frameCount);
    if (container.segments.length !== header.segmentStarts.length) {
      throw new CorruptStreamError(`${container.segments.length} SEGM chunks, FIDX lists ${header.segmentStarts.length} segments`);
    }
    checkLimits(header, bytes.length, container.conn, container.segments);
    uniformTimes(header);
    const conn = decodeConnectivity(bytes, container.conn.start, container.conn.end, header.vertexCount, header.faceCount);
    this.bytes = bytes;
    this.header = header;
    this.faces = conn.faces;
    this.order = conn.order;
    this.topology = deriveTopology(conn.faces, conn.order);
    this.weightTable = parsePred(bytes, container.pred, header.vertexCount);
    // Section 10: with any inter frame, every rank with neighbours needs its PRED key,
    // whichever segment is decoded; a stream of key frames only never uses the weights.
    const hasInterFrames = header.frameCount > header.segmentStarts.length;
    this.weights = hasInterFrames ? resolveWeights(this.topology, this.weightTable) : new Int32Array(0);
    this.meta = container.meta ? parseMeta(bytes, container.meta, header.vertexCount, header.faceCount) : null;
    this.references = container.tool ? parseTool(bytes, container.tool) : null;
    this.rotation = container.rotn !== null;
    if (container.rotn && (this.references === null || container.rotn.end !== container.rotn.start)) {
      throw new CorruptStreamError("ROTN needs a TOOL chunk and an empty payload (section 15.1)");
    }
    if (container.resc) parseResc(container.resc);
    this.adaptiveCoding = container.resc !== null;
    this.lowRank = null;
    if (container.shap) {
      const shapes = parseShapeHeader(bytes, container.shap, header.frameCount);
      const fields = header.vertexCount * (shapes.shapeCount + 1);
      if (fields > EXPANSION * (container.shap.end - container.shap.start + 64)) {
        throw new LimitExceededError(`SHAP: ${fields} vertex-fields, more than 4096 x (SHAP length + 64)`);
      }
      this.lowRank = decodeLowRank(bytes, shapes, this.topology);
    }
    this.segmentChunks = container.segments;
  }

  get vertexCount(): number { return this.header.vertexCount; }
  get faceCount(): number { return this.header.faceCount; }
  get frameCount(): number { return this.header.frameCount; }
  get times(): Float64Array { return this.header.times; }
  get fps(): number | null { return this.header.fps; }

  /** The segment holding frame `t`: the one with the largest first frame `<= t`. */
  segmentOf(t: number): number {
    const starts = this.header.segmentStarts;
    let lo = 0, hi = starts.length - 1;
    while (lo < hi) {
      const mid = (lo + hi + 1) >>> 1;
      if (starts[mid] <= t) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }

  /** Positions of frame `t` (float32, `3 * index + axis`), into `out` if given. */
  frame(t: number, out?: Float32Array): Float32Array {
    const q = this.seek(t);
    const target = out ?? new Float32Array(3 * this.vertexCount);
    const { origin, step } = this.header;
    const order = this.order;
    for (let j = 0; j < order.length; j++) {
      const o = 3 * order[j];
      // Section 4: one binary64 multiplication and addition, then rounding to float32.
      target[o] = origin[0] + q[3 * j] * step;
      target[o + 1] = origin[1] + q[3 * j + 1] * step;
      target[o + 2] = origin[2] + q[3 * j + 2] * step;
    }
    return target;
  }

  /** Integer grid coordinates `q` of frame `t` (`3 * index + axis`), into `out` if given. */
  grid(t: number, out?: Int32Array): Int32Array {
    const q = this.seek(t);
    const target = out ?? new Int32Array(3 * this.vertexCount);
    const order = this.order;
    for (let j = 0; j < order.length; j++) {
      const o = 3 * order[j];
      target[o] = q[3 * j];
      target[o + 1] = q[3 * j + 1];
      target[o + 2] = q[3 * j + 2];
    }
    return target;
  }

  /** Frames `start ..` in order, each with fresh positions. */
  *frames(start = 0): Generator<{ index: number; time: number; positions: Float32Array }> {
    for (let t = start; t < this.frameCount; t++) yield { index: t, time: this.header.times[t], positions: this.frame(t) };
  }

  /** Grid coordinates by rank of frame `t`, decoding forward from the current frame
   * when `t` is ahead of it in the same segment, else from `t`'s segment start. */
  private seek(t: number): Float64Array {
    if (!Number.isInteger(t) || t < 0 || t >= this.frameCount) throw new RangeError(`frame ${t} outside 0 .. ${this.frameCount - 1}`);
    const s = this.segmentOf(t);
    const first = this.header.segmentStarts[s];
    if (!this.segment || this.segmentIndex !== s || first + this.segment.decoded - 1 > t) {
      this.segment = null;
      const frames = (this.header.segmentStarts[s + 1] ?? this.frameCount) - first;
      const header = parseSegmentHeader(this.bytes, this.segmentChunks[s], first, frames, s, this.references,
        this.lowRank !== null, this.rotation);
      this.segment = new SegmentDecoder(this.bytes, header, this.topology, this.weightTable.weightBits, this.weights,
        this.references ?? 1, this.lowRank, undefined, this.adaptiveCoding);
      this.segmentIndex = s;
    }
    const segment = this.segment;
    try {
      while (first + segment.decoded - 1 < t) segment.next();
    } catch (error) {
      this.segment = null; // its state is undefined after an error
      throw error;
    }
    return segment.q;
  }
}

/** Opens a stream for frame-by-frame decoding (see `StreamDecoder`). */
export function openStream(bytes: Uint8Array): StreamDecoder {
  return new StreamDecoder(bytes);
}

export interface DecodeOptions {
  /** Also return the integer grid coordinates (`grid`). */
  grid?: boolean;
}

export interface Decoded {
  header: Header;
  /** T x V x 3 float32 positions, frame-major, vertices in index order. */
  positions: Float32Array;
  /** F x 3 vertex indices in output order. */
  faces: Uint32Array;
  times: Float64Array;
  fps: number | null;
  meta: Meta | null;
  /** T x V x 3 grid coordinates, with `{ grid: true }`. */
  grid?: Int32Array;
}

/** Decodes a whole stream. */
export function decode(bytes: Uint8Array, options: DecodeOptions = {}): Decoded {
  const stream = new StreamDecoder(bytes);
  const { vertexCount: V, frameCount: T } = stream;
  const positions = new Float32Array(T * V * 3);
  const grid = options.grid ? new Int32Array(T * V * 3) : undefined;
  for (let t = 0; t < T; t++) {
    stream.frame(t, positions.subarray(3 * V * t, 3 * V * (t + 1)));
    if (grid) stream.grid(t, grid.subarray(3 * V * t, 3 * V * (t + 1)));
  }
  const { header, faces, meta } = stream;
  return { header, positions, faces, times: header.times, fps: header.fps, meta, ...(grid ? { grid } : {}) };
}
