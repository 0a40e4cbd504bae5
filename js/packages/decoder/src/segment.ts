// One segment's geometry (spec sections 8, 9, 10 and the loop of section 11): the
// residual coder, the intra-frame predictor and the two-stage inter-frame predictor.

import { BASE_EXTRAPOLATION, BASE_LOW_RANK, type SegmentHeader, type ShapeHeader, type WeightTable } from "./chunks.js";
import { CorruptStreamError } from "./errors.js";
import { floorDiv, sign } from "./exact.js";
import { probabilities, RangeDecoder, type TwoRateTable, twoRateTable } from "./rangecoder.js";
import { STAGE_ADAPTIVE, STAGE_LINEAR, STAGE_ROTATION, turnedOffsets } from "./rotation.js";
import type { Topology } from "./topology.js";

/** A table layout: the part offsets of section 8.1, or of 16.4 with its `h` (6) and
 * `g` (5) history classes (section 8 is the layout with one class of each). */
interface Layout { zero: number; sign: number; prefix: number; mantissa: number; size: number; h: number; g: number }
const SECTION_8: Layout = { zero: 0, sign: 50, prefix: 155, mantissa: 2555, size: 2699, h: 1, g: 1 };
const SECTION_16: Layout = { zero: 0, sign: 300, prefix: 825, mantissa: 15225, size: 15369, h: 6, g: 5 };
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

/** `BITS[x] = bitlength(x)` for `x < 16`. */
const BITS = Uint8Array.from({ length: 16 }, (_, x) => 32 - Math.clz32(x));
/** 16.3's `h = min(bitlength(H >> 4), 5)` by `H >> 4` (`0 <= H <= 4096`). */
const H_CLASS = Uint8Array.from({ length: 257 }, (_, x) => Math.min(32 - Math.clz32(x), 5));
/** `min(x, 2)` for `x <= 256`: 8.2's `min(|p|, 2) = min(pb, 2) = pc`, and 16.3's
 * `min(bitlength(|G| >> 4), 2) = min(|G| >> 4, 2)`.  A table, because V8 compiles
 * `Math.min` into branches, which these unpredictable values would mispredict. */
const MIN2 = Uint8Array.from({ length: 257 }, (_, x) => Math.min(x, 2));

/** A class of 8.2 as a table by `K(j) = k` (0 .. 8, at most 8 neighbours) and a small
 * sum `x < columns`: `table[columns * k + x] = min(bitlength((scale * x) // k), cap)`,
 * `empty` for k = 0.  Small integers and one load instead of a float division. */
function classTable(columns: number, scale: number, cap: number, empty: number): Uint8Array {
  const table = new Uint8Array(9 * columns).fill(empty, 0, columns);
  for (let k = 1; k <= 8; k++) {
    for (let x = 0; x < columns; x++) table[columns * k + x] = Math.min(32 - Math.clz32(Math.floor((scale * x) / k)), cap);
  }
  return table;
}
/** `nb` for `S < 256` (9 for K = 0); for `S >= 256`, `(4 S) // K >= 128` and nb = 8. */
const NB = classTable(256, 4, 8, 9);
/** `|sv|` for `|T| < 16`; for `|T| >= 16`, `(2 |T|) // K >= 4` and |sv| = 3. */
const SV = classTable(16, 2, 3, 0);

/** A decoded SHAP chunk (17.1): its header, the mean M and the shapes S_k by rank. */
export interface LowRank {
  header: ShapeHeader;
  mean: Float64Array;
  shapes: Float64Array[];
}

/** 17.1: the K + 1 fields of SHAP's range-coded string, each decoded as a key frame. */
export function decodeLowRank(bytes: Uint8Array, header: ShapeHeader, topology: Topology): LowRank {
  const count = header.shapeCount + 1;
  const fields = new SegmentDecoder(bytes, { firstFrame: 0, frameCount: count, modes: new Uint8Array(0),
    bases: new Uint8Array(0), distances: new Uint8Array(0), stages: new Uint8Array(0), codedStart: header.codedStart,
    codedEnd: header.codedEnd },
  topology, 0, new Int32Array(0), 1, null, "SHAP").keyFields(count);
  return { header, mean: fields[0], shapes: fields.slice(1) };
}

/** Section 16.3's history update of component `idx` (`3 * rank + axis`) after the inter
 * frame's residual `v`; every value stays within +-4096. */
function updateHistory(H: Int32Array, G: Int32Array, idx: number, v: number): void {
  const c = v > 64 ? 64 : v < -64 ? -64 : v, h = H[idx], g = G[idx];
  H[idx] = h - (h >> 2) + 16 * Math.abs(c);
  G[idx] = g - (g >> 2) + 16 * c;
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
  private readonly weights: Int32Array;
  private readonly weightShift: number;
  private readonly rc: RangeDecoder;
  /** Section 16's coding (RESC): two-rate tables and the history H, G (3 per rank). */
  private readonly adaptive: boolean;
  private readonly layout: Layout;
  private readonly pIntra: Uint16Array;
  private readonly pInter: Uint16Array;
  private readonly tIntra: TwoRateTable;
  private readonly tInter: TwoRateTable;
  /** The tables of the frame being decoded: `P_INTRA` or `P_INTER`. */
  private P: Uint16Array;
  private two: TwoRateTable;
  private readonly H: Int32Array;
  private readonly G: Int32Array;
  private r: Float64Array;
  private rPrev: Float64Array;
  /** `sp = sign(U)` of every component (8.2).  An inter frame's `prev` is the previous
   * inter frame's residuals, so its `U`, the sum of `prev` over N(j), is that frame's `T`
   * of the same component: kept as each component is decoded (0 until the first inter
   * frame, whose `prev` is 0), instead of summing `prev` again. */
  private readonly sp: Int8Array;
  private e: Float64Array;
  private ePrev: Float64Array;
  private readonly m: Float64Array;
  private readonly lowRank: LowRank | null;
  private readonly lowRankBase: Float64Array | null;
  /** Section 15: turned offsets, availability and the adaptive choice's errors. */
  private readonly turned: Float64Array;
  private readonly available: Uint8Array;
  private readonly missLin: Float64Array;
  private readonly missRot: Float64Array;

  constructor(bytes: Uint8Array, header: SegmentHeader, topology: Topology, weightBits: number, weights: Int32Array,
    references: number, lowRank: LowRank | null = null, what = `SEGM at frame ${header.firstFrame}`, adaptive = false) {
    const n = 3 * topology.vertexCount;
    this.adaptive = adaptive;
    this.layout = adaptive ? SECTION_16 : SECTION_8;
    const size = this.layout.size;
    this.pIntra = probabilities(adaptive ? 0 : size);
    this.pInter = probabilities(adaptive ? 0 : size);
    this.tIntra = twoRateTable(adaptive ? size : 0);
    this.tInter = twoRateTable(adaptive ? size : 0);
    this.P = this.pIntra;
    this.two = this.tIntra;
    this.H = new Int32Array(adaptive ? n : 0);
    this.G = new Int32Array(adaptive ? n : 0);
    this.header = header;
    this.topology = topology;
    this.weightShift = 2 ** weightBits;
    this.weights = weights;
    this.rc = new RangeDecoder(bytes, header.codedStart, header.codedEnd, what);
    this.lowRank = lowRank;
    this.lowRankBase = lowRank ? new Float64Array(n) : null;
    this.history = [new Float64Array(n)];
    this.references = references;
    this.r = new Float64Array(n);
    this.rPrev = new Float64Array(n);
    this.sp = new Int8Array(n);
    this.e = new Float64Array(n);
    this.ePrev = new Float64Array(n);
    this.m = new Float64Array(n);
    const rotating = header.stages.some((stage) => stage !== STAGE_LINEAR);
    this.turned = new Float64Array(rotating ? n : 0);
    this.available = new Uint8Array(rotating ? topology.vertexCount : 0);
    this.missLin = new Float64Array(rotating ? topology.vertexCount : 0);
    this.missRot = new Float64Array(rotating ? topology.vertexCount : 0);
  }

  /** Grid coordinates by rank of the frame last decoded, `3 * rank + axis`. */
  get q(): Float64Array {
    return this.history[0];
  }

  /** Decodes the segment's next frame into `q`. */
  next(): void {
    if (this.decoded === 0) {
      // Key frame: prev = 0.  rPrev and ePrev stay zero for the first inter frame.
      this.residuals();
      this.intra();
    } else {
      this.inter(this.decoded - 1);
      const e = this.e, r = this.r;
      this.e = this.ePrev; this.ePrev = e;
      this.r = this.rPrev; this.rPrev = r;
    }
    this.decoded += 1;
  }

  /** `count` key frames in a row (17.1: SHAP's fields), each a copy. */
  keyFields(count: number): Float64Array[] {
    const fields: Float64Array[] = [];
    for (let f = 0; f < count; f++) {
      this.residuals();
      this.intra();
      fields.push(this.q.slice());
    }
    return fields;
  }

  /** 17.2: the low-rank base of frame `t` into `lowRankBase`.  The sum of K products of
   * at most 2^16 x 2^30 stays below 2^50: exact in float64. */
  private computeLowRankBase(t: number): Float64Array {
    const { header, mean, shapes } = this.lowRank!;
    const b = this.lowRankBase!;
    const K = header.shapeCount, scale = 2 ** (header.shapeBits + header.weightBits), half = Math.floor(scale / 2);
    const w = header.weights;
    for (let idx = 0; idx < b.length; idx++) {
      let sum = 0;
      for (let k = 0; k < K; k++) sum += w[t * K + k] * shapes[k][idx];
      const value = mean[idx] + Math.floor((sum + half) / scale);
      if (value > 2 ** 31 || value < -(2 ** 31)) throw new CorruptStreamError(`frame ${t}: low-rank base ${value} beyond 2^31`);
      b[idx] = value;
    }
    return b;
  }

  /** 8.3 `residuals(INTRA, prev = 0)` into `this.r`, with the contexts of 8.2, for a key
   * frame (inter frames fuse it with their reconstruction, `inter`).  A key frame is its
   * segment's first (or a field of SHAP, which has no inter frames), so `rPrev`, `sp` and
   * the history H, G (16.3) are still zero.  The sums of the three axes are taken in one
   * pass over N(j). */
  private residuals(): void {
    const { neighbourStart, neighbours, vertexCount } = this.topology;
    const r = this.r;
    this.P = this.pIntra;
    this.two = this.tIntra;
    for (let j = 0; j < vertexCount; j++) {
      const from = neighbourStart[j], to = neighbourStart[j + 1], k = to - from;
      let S0 = 0, S1 = 0, S2 = 0, T0 = 0, T1 = 0, T2 = 0;
      for (let i = from; i < to; i++) {
        const u = 3 * neighbours[i];
        const x = r[u], y = r[u + 1], z = r[u + 2];
        S0 += Math.abs(x); S1 += Math.abs(y); S2 += Math.abs(z);
        T0 += x; T1 += y; T2 += z;
      }
      const o = 3 * j;
      r[o] = this.contextual(o, k, S0, T0);
      r[o + 1] = this.contextual(o + 1, k, S1, T1);
      r[o + 2] = this.contextual(o + 2, k, S2, T2);
    }
  }

  /** Component `idx` (`3 * rank + axis`) of the frame's residuals: the contexts of 8.2
   * from its sums `S`, `T`, `p = prev[idx]` and `sp[idx]` (and 16.3's `h`, `g` from the
   * history), and `decode_component` (8.3, or 16.4 with RESC) with the frame's tables
   * `P`, `two`.  The zero flag needs only `m` and `h`; the other contexts are computed
   * when it is 1.  Few arguments: V8 passes each one tagged, and this runs 3 V times a
   * frame. */
  private contextual(idx: number, k: number, S: number, T: number): number {
    const rc = this.rc, L = this.layout, adaptive = this.adaptive, P = this.P, two = this.two;
    const p = this.rPrev[idx], Hv = adaptive ? this.H[idx] : 0, Gv = adaptive ? this.G[idx] : 0;
    const absP = Math.abs(p);
    const pb = absP < 8 ? BITS[absP] : 4;
    const m = (S < 256 ? NB[256 * k + S] : 8) * 5 + pb;
    const mh = adaptive ? m * 6 + H_CLASS[Hv >> 4] : m;
    if ((adaptive ? rc.bit2(two, L.zero + mh) : rc.bit(P, L.zero + mh)) === 0) return 0;
    const signT = sign(T), signP = sign(p), absT = Math.abs(T);
    const sv = signT * (absT < 16 ? SV[16 * k + absT] : 3);
    const pv = signP * MIN2[pb];
    const signEntry = ((sv + 3) * 5 + pv + 2) * 3 + this.sp[idx] + 1;
    // 16.3: g = sign(G) * min(bitlength(|G| >> 4), 2).
    const neg = adaptive
      ? rc.bit2(two, L.sign + signEntry * 5 + sign(Gv) * MIN2[Math.abs(Gv) >> 4] + 2)
      : rc.bit(P, L.sign + signEntry);
    const s = 1 - 2 * neg;
    const agree = s * sign(signT + signP) + 1;
    const prefix = L.prefix + (mh * 3 + agree) * 16;
    let n = 1;
    while ((adaptive ? rc.bit2(two, prefix + Math.min(n - 1, 15)) : rc.bit(P, prefix + Math.min(n - 1, 15))) === 1) {
      n += 1;
      if (n > MAX_BITS) throw new CorruptStreamError("residual longer than 48 bits");
    }
    let mag = 1;
    if (n >= 2) {
      const base = L.mantissa + (MIN2[pb] * 16 + Math.min(n - 2, 15)) * 3;
      const b1 = adaptive ? rc.bit2(two, base) : rc.bit(P, base);
      mag = 2 + b1;
      if (n >= 3) {
        mag = 2 * mag + (adaptive ? rc.bit2(two, base + 1 + b1) : rc.bit(P, base + 1 + b1));
        mag = mag * 2 ** (n - 3) + rc.direct(n - 3);
      }
    }
    if (mag > MAX_RESIDUAL) throw new CorruptStreamError("residual magnitude above 2^47");
    return s * mag;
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

  /** An inter frame: its residuals (section 8, kind INTER, prev = the previous frame's)
   * and section 10 from the base of section 14.3 (the previous frame without TOOL), for
   * the inter frame with index `i` in the header's mode lists.  One pass over the ranks:
   * rank j's residuals need only earlier ranks' residuals, and its reconstruction only
   * its own residual and earlier ranks' motion and errors, so each neighbour list is
   * read once for the contexts of 8.2 and the sums of section 10 together (the bits are
   * read in the same rank order as by `residuals`). */
  private inter(i: number): void {
    const { neighbourStart, neighbours, vertexCount } = this.topology;
    const weights = this.weights;
    const mode = this.header.modes[i], kind = this.header.bases[i], stage = this.header.stages[i];
    const history = this.history;
    // Section 15.3: the ring rotations from the two previous frames, before a buffer is reused.
    const turned = this.turned, available = this.available, missLin = this.missLin, missRot = this.missRot;
    if (stage !== STAGE_LINEAR) turnedOffsets(history[1], history[0], this.topology, turned, available);
    const base = kind === BASE_LOW_RANK ? this.computeLowRankBase(this.header.firstFrame + i + 1)
      : history[this.header.distances[i] - 1];
    const older = kind === BASE_EXTRAPOLATION ? history[1] : null;
    // The new frame reuses the buffer of the frame that drops out of the last R (every
    // index is read from the base before it is written, so that buffer may be the base).
    const q = history.length === this.references ? history.pop()! : new Float64Array(3 * vertexCount);
    history.unshift(q);
    const e = this.e, ePrev = this.ePrev, m = this.m, r = this.r, sp = this.sp;
    this.P = this.pInter;
    this.two = this.tInter;
    const H = this.H, G = this.G, adaptive = this.adaptive;
    const shift = this.weightShift, half = shift / 2;
    for (let j = 0; j < vertexCount; j++) {
      const from = neighbourStart[j], to = neighbourStart[j + 1], k = to - from;
      let S0 = 0, S1 = 0, S2 = 0, T0 = 0, T1 = 0, T2 = 0;
      let w0 = 0, w1 = 0, w2 = 0;
      let c0 = 0, c1 = 0, c2 = 0, lin = 0, rot = 0;
      if (stage !== STAGE_LINEAR) {
        for (let n = from; n < to; n++) {
          const u = neighbours[n];
          c0 += q[3 * u]; c1 += q[3 * u + 1]; c2 += q[3 * u + 2];
          lin += missLin[u]; rot += missRot[u];
        }
      }
      for (let n = from; n < to; n++) {
        const u = 3 * neighbours[n], w = weights[n];
        const x = r[u], y = r[u + 1], z = r[u + 2];
        S0 += Math.abs(x); S1 += Math.abs(y); S2 += Math.abs(z);
        T0 += x; T1 += y; T2 += z;
        w0 += w * m[u]; w1 += w * m[u + 1]; w2 += w * m[u + 2];
      }
      const o = 3 * j;
      r[o] = this.contextual(o, k, S0, T0);
      r[o + 1] = this.contextual(o + 1, k, S1, T1);
      r[o + 2] = this.contextual(o + 2, k, S2, T2);
      sp[o] = sign(T0); sp[o + 1] = sign(T1); sp[o + 2] = sign(T2);
      if (adaptive) {
        updateHistory(H, G, o, r[o]);
        updateHistory(H, G, o + 1, r[o + 1]);
        updateHistory(H, G, o + 2, r[o + 2]);
      }
      // mhat = (sum + 2^(P-1)) >> P: division by a power of two is exact, then floor.
      const l0 = Math.floor((w0 + half) / shift), l1 = Math.floor((w1 + half) / shift), l2 = Math.floor((w2 + half) / shift);
      let mhat0 = l0, mhat1 = l1, mhat2 = l2, r0 = 0, r1 = 0, r2 = 0;
      const rotates = stage !== STAGE_LINEAR && available[j] === 1;
      if (rotates) {
        const round = Math.floor(k / 2);
        r0 = floorDiv(c0 + turned[o] + round, k) - base[o];
        r1 = floorDiv(c1 + turned[o + 1] + round, k) - base[o + 1];
        r2 = floorDiv(c2 + turned[o + 2] + round, k) - base[o + 2];
        if (stage === STAGE_ROTATION || rot < lin) { mhat0 = r0; mhat1 = r1; mhat2 = r2; }
      }
      let h0 = 0, h1 = 0, h2 = 0;
      if (mode === 1) {
        h0 = ePrev[o]; h1 = ePrev[o + 1]; h2 = ePrev[o + 2];
      } else if (mode === 2 && k > 0) {
        let e0 = 0, e1 = 0, e2 = 0;
        for (let n = from; n < to; n++) {
          const u = 3 * neighbours[n];
          e0 += e[u]; e1 += e[u + 1]; e2 += e[u + 2];
        }
        const round = Math.floor(k / 2);
        h0 = floorDiv(e0 + round, k); h1 = floorDiv(e1 + round, k); h2 = floorDiv(e2 + round, k);
      }
      this.reconstruct(q, base, older, o, h0, mhat0, j);
      this.reconstruct(q, base, older, o + 1, h1, mhat1, j);
      this.reconstruct(q, base, older, o + 2, h2, mhat2, j);
      if (stage === STAGE_ADAPTIVE) {
        missLin[j] = Math.abs(m[o] - l0) + Math.abs(m[o + 1] - l1) + Math.abs(m[o + 2] - l2);
        missRot[j] = rotates ? Math.abs(m[o] - r0) + Math.abs(m[o + 1] - r1) + Math.abs(m[o + 2] - r2) : missLin[j];
      }
    }
  }

  /** `e = ehat + r; m = mhat + e; q_t = base + m` for one component, the base being
   * the reference frame or the extrapolation `2 base - older` (section 14.3). */
  private reconstruct(q: Float64Array, base: Float64Array, older: Float64Array | null, idx: number, ehat: number,
    mhat: number, j: number): void {
    const e = ehat + this.r[idx];
    this.e[idx] = e;
    const motion = mhat + e;
    this.m[idx] = motion;
    const value = (older ? 2 * base[idx] - older[idx] : base[idx]) + motion;
    checkGrid(value, j);
    q[idx] = value;
  }
}
