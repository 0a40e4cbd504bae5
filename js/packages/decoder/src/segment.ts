// One segment's geometry (spec sections 8, 9, 10 and the loop of section 11): the
// residual coder, the intra-frame predictor and the two-stage inter-frame predictor.

import { BASE_EXTRAPOLATION, type SegmentHeader, type WeightTable } from "./chunks.js";
import { CorruptStreamError } from "./errors.js";
import { bitLength, floorDiv, sign } from "./exact.js";
import { probabilities, RangeDecoder } from "./rangecoder.js";
import type { Topology } from "./topology.js";

const TABLE_SIZE = 2699;
const ZERO = 0;
const SIGN = 50;
const PREFIX = 155;
const MANTISSA = 2555;
const MAX_BITS = 48;
const MAX_RESIDUAL = 2 ** 47;
const GRID_BOUND = 2 ** 30;
/** Parallelogram sums stay below 2^53 for up to 2^21 candidates of magnitude 3 * 2^30. */
const EXACT_CANDIDATES = 2 ** 21;

/** Per-rank weights W(j), aligned with the topology's neighbour lists. */
export function resolveWeights(topology: Topology, table: WeightTable): Int32Array {
  const weights = new Int32Array(topology.neighbours.length);
  for (let j = 0; j < topology.vertexCount; j++) {
    const from = topology.neighbourStart[j];
    if (topology.neighbourStart[j + 1] === from) continue;
    const w = table.weights.get(topology.keys[j]);
    if (!w) throw new CorruptStreamError(`PRED has no entry for the pattern key of rank ${j}`);
    weights.set(w, from);
  }
  return weights;
}

function checkGrid(q: number, j: number): void {
  if (q > GRID_BOUND || q < -GRID_BOUND) throw new CorruptStreamError(`grid coordinate ${q} of rank ${j} beyond 2^30`);
}

/** Decodes the frames of one segment in order; holds O(V) state, times R frames of
 * grid coordinates for a stream with TOOL (section 14.4). */
export class SegmentDecoder {
  readonly header: SegmentHeader;
  /** The last min(R, decoded) frames of the segment, newest first, `3 * rank + axis`. */
  private history: Float64Array[];
  private readonly references: number;
  /** Frames of the segment decoded so far (0 before the key frame). */
  decoded = 0;
  private readonly topology: Topology;
  private readonly weightsFor: () => Int32Array;
  private readonly weightShift: number;
  private readonly rc: RangeDecoder;
  private readonly pIntra = probabilities(TABLE_SIZE);
  private readonly pInter = probabilities(TABLE_SIZE);
  private r: Float64Array;
  private rPrev: Float64Array;
  private e: Float64Array;
  private ePrev: Float64Array;
  private readonly m: Float64Array;

  constructor(bytes: Uint8Array, header: SegmentHeader, topology: Topology, weightBits: number, weightsFor: () => Int32Array,
    references: number) {
    const n = 3 * topology.vertexCount;
    this.header = header;
    this.topology = topology;
    this.weightShift = 2 ** weightBits;
    this.weightsFor = weightsFor;
    this.rc = new RangeDecoder(bytes, header.codedStart, header.codedEnd, `SEGM at frame ${header.firstFrame}`);
    this.history = [new Float64Array(n)];
    this.references = references;
    this.r = new Float64Array(n);
    this.rPrev = new Float64Array(n);
    this.e = new Float64Array(n);
    this.ePrev = new Float64Array(n);
    this.m = new Float64Array(n);
  }

  /** Grid coordinates by rank of the frame last decoded, `3 * rank + axis`. */
  get q(): Float64Array {
    return this.history[0];
  }

  /** Decodes the segment's next frame into `q`. */
  next(): void {
    if (this.decoded === 0) {
      // Key frame: prev = 0.  rPrev and ePrev stay zero for the first inter frame.
      this.residuals(this.pIntra, this.rPrev);
      this.intra();
    } else {
      this.residuals(this.pInter, this.rPrev);
      this.inter(this.decoded - 1);
      [this.e, this.ePrev] = [this.ePrev, this.e];
      [this.r, this.rPrev] = [this.rPrev, this.r];
    }
    this.decoded += 1;
  }

  /** 8.3 `decode_component`. */
  private component(P: Uint16Array, m: number, sv: number, pv: number, sp: number, lean: number, pc: number): number {
    const rc = this.rc;
    if (rc.bit(P, ZERO + m) === 0) return 0;
    const neg = rc.bit(P, SIGN + ((sv + 3) * 5 + pv + 2) * 3 + sp + 1);
    const s = 1 - 2 * neg;
    const agree = s * lean + 1;
    const prefix = PREFIX + (m * 3 + agree) * 16;
    let n = 1;
    while (rc.bit(P, prefix + Math.min(n - 1, 15)) === 1) {
      n += 1;
      if (n > MAX_BITS) throw new CorruptStreamError("residual longer than 48 bits");
    }
    let mag = 1;
    if (n >= 2) {
      const base = MANTISSA + (pc * 16 + Math.min(n - 2, 15)) * 3;
      const b1 = rc.bit(P, base);
      mag = 2 + b1;
      if (n >= 3) {
        mag = 2 * mag + rc.bit(P, base + 1 + b1);
        mag = mag * 2 ** (n - 3) + rc.direct(n - 3);
      }
    }
    if (mag > MAX_RESIDUAL) throw new CorruptStreamError("residual magnitude above 2^47");
    return s * mag;
  }

  /** 8.3 `residuals(kind, prev)` into `this.r`, with the contexts of 8.2. */
  private residuals(P: Uint16Array, prev: Float64Array): void {
    const { neighbourStart, neighbours, vertexCount } = this.topology;
    const r = this.r;
    for (let j = 0; j < vertexCount; j++) {
      const from = neighbourStart[j], to = neighbourStart[j + 1], k = to - from;
      for (let axis = 0; axis < 3; axis++) {
        let S = 0, T = 0, U = 0;
        for (let i = from; i < to; i++) {
          const u = 3 * neighbours[i] + axis;
          const x = r[u];
          S += x < 0 ? -x : x;
          T += x;
          U += prev[u];
        }
        const p = prev[3 * j + axis];
        const absP = p < 0 ? -p : p;
        let nb = 9, sv = 0;
        const signT = sign(T);
        if (k > 0) {
          nb = Math.min(bitLength(floorDiv(4 * S, k)), 8);
          sv = signT * Math.min(bitLength(floorDiv(2 * (T < 0 ? -T : T), k)), 3);
        }
        const pb = Math.min(bitLength(absP), 4);
        const signP = sign(p);
        r[3 * j + axis] = this.component(P, nb * 5 + pb, sv, signP * Math.min(absP, 2), sign(U), sign(signT + signP), Math.min(pb, 2));
      }
    }
  }

  /** Section 9. */
  private intra(): void {
    const { neighbourStart, neighbours, candidateStart, vertexCount } = this.topology;
    const q = this.q, r = this.r;
    for (let j = 0; j < vertexCount; j++) {
      const cFrom = candidateStart[j], cTo = candidateStart[j + 1], nP = cTo - cFrom;
      const from = neighbourStart[j], k = neighbourStart[j + 1] - from;
      for (let axis = 0; axis < 3; axis++) {
        let pred: number;
        if (nP > 0) {
          pred = nP <= EXACT_CANDIDATES ? this.parallelogram(cFrom, cTo, axis) : this.parallelogramBig(cFrom, cTo, axis);
        } else if (k > 0) {
          let sum = 0;
          for (let i = from; i < from + k; i++) sum += q[3 * neighbours[i] + axis];
          pred = floorDiv(sum + Math.floor(k / 2), k);
        } else {
          pred = j > 0 ? q[3 * (j - 1) + axis] : 0;
        }
        const value = pred + r[3 * j + axis];
        checkGrid(value, j);
        q[3 * j + axis] = value;
      }
    }
  }

  private parallelogram(cFrom: number, cTo: number, axis: number): number {
    const q = this.q, c = this.topology.candidates;
    let sum = 0;
    for (let i = cFrom; i < cTo; i++) sum += q[3 * c[3 * i] + axis] + q[3 * c[3 * i + 1] + axis] - q[3 * c[3 * i + 2] + axis];
    const nP = cTo - cFrom;
    return floorDiv(sum + Math.floor(nP / 2), nP);
  }

  /** The same with BigInt, for more candidates than float64 sums hold exactly. */
  private parallelogramBig(cFrom: number, cTo: number, axis: number): number {
    const q = this.q, c = this.topology.candidates;
    let sum = 0n;
    for (let i = cFrom; i < cTo; i++) sum += BigInt(q[3 * c[3 * i] + axis] + q[3 * c[3 * i + 1] + axis] - q[3 * c[3 * i + 2] + axis]);
    const nP = BigInt(cTo - cFrom);
    const t = sum + nP / 2n;
    let quotient = t / nP; // truncates towards zero; make it floor
    if (t % nP !== 0n && t < 0n) quotient -= 1n;
    return Number(quotient);
  }

  /** Section 10, from the base of section 14.3 (the previous frame without TOOL), of
   * the inter frame with index `i` in the header's mode lists. */
  private inter(i: number): void {
    const { neighbourStart, neighbours, vertexCount } = this.topology;
    const weights = this.weightsFor();
    const mode = this.header.modes[i], kind = this.header.bases[i];
    const history = this.history;
    const b = history[this.header.distances[i] - 1], older = kind === BASE_EXTRAPOLATION ? history[1] : null;
    // The new frame reuses the buffer of the frame that drops out of the last R (every
    // index is read from the base before it is written, so that buffer may be the base).
    const q = history.length === this.references ? history.pop()! : new Float64Array(3 * vertexCount);
    history.unshift(q);
    const r = this.r, e = this.e, ePrev = this.ePrev, m = this.m;
    const shift = this.weightShift, half = shift / 2;
    for (let j = 0; j < vertexCount; j++) {
      const from = neighbourStart[j], to = neighbourStart[j + 1], k = to - from;
      for (let axis = 0; axis < 3; axis++) {
        let weighted = 0;
        for (let i = from; i < to; i++) weighted += weights[i] * m[3 * neighbours[i] + axis];
        const mhat = k > 0 ? Math.floor((weighted + half) / shift) : 0;
        let ehat = 0;
        if (mode === 1) {
          ehat = ePrev[3 * j + axis];
        } else if (mode === 2 && k > 0) {
          let sum = 0;
          for (let i = from; i < to; i++) sum += e[3 * neighbours[i] + axis];
          ehat = floorDiv(sum + Math.floor(k / 2), k);
        }
        const idx = 3 * j + axis;
        e[idx] = ehat + r[idx];
        m[idx] = mhat + e[idx];
        const value = (older ? 2 * b[idx] - older[idx] : b[idx]) + m[idx];
        checkGrid(value, j);
        q[idx] = value;
      }
    }
  }
}
