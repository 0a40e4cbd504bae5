// The structures of spec section 6, derived from the decoded faces and coding order.

import { patternKey } from "./chunks.js";

export const MAX_NEIGHBOURS = 8;

export interface Topology {
  vertexCount: number;
  /** N(j) of rank j is `neighbours[neighbourStart[j] .. neighbourStart[j + 1]]`, ascending. */
  neighbourStart: Int32Array;
  neighbours: Int32Array;
  /** key(j) = K(j) * 2^28 + mask(j). */
  keys: Float64Array;
  /** P(j), the distinct parallelogram candidates (a, b, c) of rank j, are the triples
   * at `candidateStart[j] .. candidateStart[j + 1]` of `candidates` (3 entries each). */
  candidateStart: Int32Array;
  candidates: Int32Array;
}

/** Sorted, de-duplicated lists of the lower-ranked edge neighbours E(j) of every rank. */
function lowerNeighbours(faceRanks: Int32Array, vertexCount: number): { start: Int32Array; list: Int32Array } {
  const counts = new Int32Array(vertexCount + 1);
  const sides = (visit: (lo: number, hi: number) => void) => {
    for (let i = 0; i < faceRanks.length; i += 3) {
      for (let e = 0; e < 3; e++) {
        const x = faceRanks[i + e], y = faceRanks[i + ((e + 1) % 3)];
        if (x !== y) visit(Math.min(x, y), Math.max(x, y));
      }
    }
  };
  sides((_lo, hi) => { counts[hi + 1] += 1; });
  for (let j = 0; j < vertexCount; j++) counts[j + 1] += counts[j];
  const fill = counts.slice(0, vertexCount);
  const raw = new Int32Array(counts[vertexCount]);
  sides((lo, hi) => { raw[fill[hi]++] = lo; });
  const start = new Int32Array(vertexCount + 1);
  let n = 0;
  for (let j = 0; j < vertexCount; j++) {
    const seg = raw.subarray(counts[j], counts[j + 1]);
    if (seg.length > 1) seg.sort();
    start[j] = n;
    for (let i = 0; i < seg.length; i++) if (i === 0 || seg[i] !== seg[i - 1]) raw[n++] = seg[i];
  }
  start[vertexCount] = n;
  return { start, list: raw.slice(0, n) };
}

function contains(list: Int32Array, from: number, to: number, x: number): boolean {
  let lo = from, hi = to;
  while (lo < hi) {
    const mid = (lo + hi) >>> 1;
    if (list[mid] < x) lo = mid + 1;
    else hi = mid;
  }
  return lo < to && list[lo] === x;
}

/** P(j) of every rank: for each proper face with largest rank v and other ranks a < b,
 * every other proper face with a and b and third rank c < v gives (a, b, c). */
function parallelograms(faceRanks: Int32Array, vertexCount: number): { start: Int32Array; list: Int32Array } {
  const proper: number[] = [];
  for (let f = 0; f < faceRanks.length / 3; f++) {
    const x = faceRanks[3 * f], y = faceRanks[3 * f + 1], z = faceRanks[3 * f + 2];
    if (x !== y && y !== z && x !== z) proper.push(f);
  }
  // Every (edge, face) pair of the proper faces, sorted by the edge's key lo * V + hi
  // (below 2^52, exact).
  const edgeKeys = new Float64Array(3 * proper.length);
  const edgeFace = new Int32Array(3 * proper.length);
  const edgeThird = new Int32Array(3 * proper.length);
  proper.forEach((f, i) => {
    for (let e = 0; e < 3; e++) {
      const x = faceRanks[3 * f + e], y = faceRanks[3 * f + ((e + 1) % 3)], z = faceRanks[3 * f + ((e + 2) % 3)];
      edgeKeys[3 * i + e] = Math.min(x, y) * vertexCount + Math.max(x, y);
      edgeFace[3 * i + e] = f;
      edgeThird[3 * i + e] = z;
    }
  });
  const byKey = new Uint32Array(edgeKeys.length);
  for (let i = 0; i < byKey.length; i++) byKey[i] = i;
  byKey.sort((i, j) => edgeKeys[i] - edgeKeys[j]);
  const sortedKeys = Float64Array.from(byKey, (i) => edgeKeys[i]);
  const firstWithKey = (key: number): number => {
    let lo = 0, hi = sortedKeys.length;
    while (lo < hi) {
      const mid = (lo + hi) >>> 1;
      if (sortedKeys[mid] < key) lo = mid + 1;
      else hi = mid;
    }
    return lo;
  };
  const perVertex: number[][] = Array.from({ length: vertexCount }, () => []);
  for (const f of proper) {
    const x = faceRanks[3 * f], y = faceRanks[3 * f + 1], z = faceRanks[3 * f + 2];
    const v = Math.max(x, y, z);
    const a = Math.min(x, y, z);
    const b = x + y + z - v - a;
    const key = a * vertexCount + b;
    for (let i = firstWithKey(key); i < sortedKeys.length && sortedKeys[i] === key; i++) {
      const g = byKey[i];
      if (edgeFace[g] !== f && edgeThird[g] < v) perVertex[v].push(a, b, edgeThird[g]);
    }
  }
  const start = new Int32Array(vertexCount + 1);
  const list: number[] = [];
  for (let v = 0; v < vertexCount; v++) {
    start[v] = list.length / 3;
    const c = perVertex[v];
    const triples = Array.from({ length: c.length / 3 }, (_, i) => [c[3 * i], c[3 * i + 1], c[3 * i + 2]]);
    triples.sort((p, q) => p[0] - q[0] || p[1] - q[1] || p[2] - q[2]);
    triples.forEach((t, i) => {
      const u = triples[i - 1];
      if (i === 0 || u[0] !== t[0] || u[1] !== t[1] || u[2] !== t[2]) list.push(t[0], t[1], t[2]);
    });
  }
  start[vertexCount] = list.length / 3;
  return { start, list: Int32Array.from(list) };
}

/** Section 6 from the faces (vertex indices) and `order` (rank -> index). */
export function deriveTopology(faces: Uint32Array, order: Int32Array): Topology {
  const vertexCount = order.length;
  const rank = new Int32Array(vertexCount);
  for (let r = 0; r < vertexCount; r++) rank[order[r]] = r;
  const faceRanks = Int32Array.from(faces, (v) => rank[v]);
  const lower = lowerNeighbours(faceRanks, vertexCount);
  const neighbourStart = new Int32Array(vertexCount + 1);
  const neighbours: number[] = [];
  const keys = new Float64Array(vertexCount);
  for (let j = 0; j < vertexCount; j++) {
    neighbourStart[j] = neighbours.length;
    const from = Math.max(lower.start[j], lower.start[j + 1] - MAX_NEIGHBOURS), to = lower.start[j + 1];
    const k = to - from;
    let mask = 0, bit = 1;
    for (let m = from; m < to; m++) {
      for (let n = m + 1; n < to; n++) {
        const um = lower.list[m], un = lower.list[n];
        if (contains(lower.list, lower.start[un], lower.start[un + 1], um)) mask += bit;
        bit *= 2;
      }
      neighbours.push(lower.list[m]);
    }
    keys[j] = patternKey(k, mask);
  }
  neighbourStart[vertexCount] = neighbours.length;
  const p = parallelograms(faceRanks, vertexCount);
  return {
    vertexCount, neighbourStart, neighbours: Int32Array.from(neighbours), keys,
    candidateStart: p.start, candidates: p.list,
  };
}
