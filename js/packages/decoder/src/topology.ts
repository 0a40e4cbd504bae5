// The structures of spec section 6, derived from the decoded faces and coding order.

import { patternKey } from "./chunks.js";
import { LimitExceededError } from "./errors.js";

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
  /** The ring of rank j (section 15.1): all its neighbours, ascending, at most the
   * MAX_RING largest: `ring[ringStart[j] .. ringStart[j + 1]]`. */
  ringStart: Int32Array;
  ring: Int32Array;
}

export const MAX_RING = 8;

/** Section 15.1: every rank's ring, from the lower neighbour lists E(j). */
function rings(lower: { start: Int32Array; list: Int32Array }, vertexCount: number): { start: Int32Array; list: Int32Array } {
  const higher = new Int32Array(vertexCount + 1);
  for (let n = 0; n < lower.list.length; n++) higher[lower.list[n] + 1] += 1;
  for (let j = 0; j < vertexCount; j++) higher[j + 1] += higher[j];
  const fill = higher.slice(0, vertexCount);
  const up = new Int32Array(lower.list.length);
  // Ranks j ascending, so each list of higher neighbours is filled in ascending order.
  for (let j = 0; j < vertexCount; j++) {
    for (let n = lower.start[j]; n < lower.start[j + 1]; n++) up[fill[lower.list[n]]++] = j;
  }
  // The ring is E(j) followed by the higher neighbours (all of E(j) are below j, the others
  // above): ascending, of which the last MAX_RING are kept.  Each edge is in two rings.
  const start = new Int32Array(vertexCount + 1);
  const list = new Int32Array(2 * lower.list.length);
  let n = 0;
  for (let j = 0; j < vertexCount; j++) {
    start[j] = n;
    let skip = lower.start[j + 1] - lower.start[j] + higher[j + 1] - higher[j] - MAX_RING;
    for (let i = lower.start[j]; i < lower.start[j + 1]; i++) if (skip-- <= 0) list[n++] = lower.list[i];
    for (let i = higher[j]; i < higher[j + 1]; i++) if (skip-- <= 0) list[n++] = up[i];
  }
  start[vertexCount] = n;
  return { start, list: list.slice(0, n) };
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

/** Stable counting sort of `items` by `key(item)` in `0 .. size - 1`. */
function countingSort(items: Int32Array, key: Int32Array, size: number): Int32Array {
  const start = new Int32Array(size + 1);
  for (let i = 0; i < items.length; i++) start[key[items[i]] + 1] += 1;
  for (let k = 0; k < size; k++) start[k + 1] += start[k];
  const out = new Int32Array(items.length);
  for (let i = 0; i < items.length; i++) out[start[key[items[i]]]++] = items[i];
  return out;
}

/** Sorts the triples `raw[3 from .. 3 to]` lexicographically, in place. */
function sortTriples(raw: Int32Array, from: number, to: number): void {
  const before = (i: number, j: number) =>
    raw[i] - raw[j] || raw[i + 1] - raw[j + 1] || raw[i + 2] - raw[j + 2];
  if (to - from <= 16) {
    for (let i = from + 1; i < to; i++) {
      const x = raw[3 * i], y = raw[3 * i + 1], z = raw[3 * i + 2];
      let k = i - 1;
      for (; k >= from && (raw[3 * k] - x || raw[3 * k + 1] - y || raw[3 * k + 2] - z) > 0; k--) {
        raw[3 * k + 3] = raw[3 * k]; raw[3 * k + 4] = raw[3 * k + 1]; raw[3 * k + 5] = raw[3 * k + 2];
      }
      raw[3 * k + 3] = x; raw[3 * k + 4] = y; raw[3 * k + 5] = z;
    }
    return;
  }
  const order = Array.from({ length: to - from }, (_, i) => 3 * (from + i)).sort(before);
  const copy = order.flatMap((i) => [raw[i], raw[i + 1], raw[i + 2]]);
  raw.set(copy, 3 * from);
}

/** The limit on the work of P(j) (spec 1.1, sections 6 and 12): with m(e) the number of
 * proper faces that have edge e as a side, the sum of m(e)^2 over the edges may be at
 * most 16 (V + F) + 65536.  The sides come sorted by edge; the k-th side of an edge adds
 * 2k - 1 to the sum (so m sides add m^2), and the check stops at the first excess, so
 * the sum stays a small exact integer. */
function checkParallelogramWork(sorted: Int32Array, lo: Int32Array, hi: Int32Array, vertexCount: number, faceCount: number): void {
  const limit = 16 * (vertexCount + faceCount) + 65536;
  let work = 0, run = 0;
  for (let i = 0; i < sorted.length; i++) {
    const s = sorted[i], t = sorted[i - 1];
    run = i > 0 && lo[s] === lo[t] && hi[s] === hi[t] ? run + 1 : 1;
    work += 2 * run - 1;
    if (work > limit) throw new LimitExceededError(`faces sharing edges: parallelogram work above 16 (V + F) + 65536 = ${limit}`);
  }
}

/** P(j) of every rank: for each proper face with largest rank v and other ranks a < b,
 * every other proper face with a and b and third rank c < v gives (a, b, c). */
function parallelograms(faceRanks: Int32Array, vertexCount: number): { start: Int32Array; list: Int32Array } {
  let properCount = 0;
  const proper = new Int32Array(faceRanks.length / 3);
  for (let f = 0; f < proper.length; f++) {
    const x = faceRanks[3 * f], y = faceRanks[3 * f + 1], z = faceRanks[3 * f + 2];
    if (x !== y && y !== z && x !== z) proper[properCount++] = f;
  }
  // Every side of every proper face as a record (lo, hi, third, face), sorted by
  // (lo, hi) with two stable counting sorts; `sideStart[lo]` indexes the records.
  const n = 3 * properCount;
  const lo = new Int32Array(n), hi = new Int32Array(n), third = new Int32Array(n), face = new Int32Array(n);
  for (let i = 0; i < properCount; i++) {
    const f = proper[i];
    for (let e = 0; e < 3; e++) {
      const x = faceRanks[3 * f + e], y = faceRanks[3 * f + ((e + 1) % 3)];
      lo[3 * i + e] = Math.min(x, y); hi[3 * i + e] = Math.max(x, y);
      third[3 * i + e] = faceRanks[3 * f + ((e + 2) % 3)]; face[3 * i + e] = f;
    }
  }
  const identity = new Int32Array(n);
  for (let i = 0; i < n; i++) identity[i] = i;
  const sorted = countingSort(countingSort(identity, hi, vertexCount), lo, vertexCount);
  checkParallelogramWork(sorted, lo, hi, vertexCount, faceRanks.length / 3);
  const sideStart = new Int32Array(vertexCount + 1);
  for (let i = 0; i < n; i++) sideStart[lo[i] + 1] += 1;
  for (let v = 0; v < vertexCount; v++) sideStart[v + 1] += sideStart[v];
  /** The first record of side (a, b), a < b, or past its bucket: binary search by hi. */
  const firstSide = (a: number, b: number): number => {
    let l = sideStart[a], h = sideStart[a + 1];
    while (l < h) {
      const mid = (l + h) >>> 1;
      if (hi[sorted[mid]] < b) l = mid + 1;
      else h = mid;
    }
    return l;
  };
  // Two passes over the candidates (count, then fill), grouped by v.
  const start = new Int32Array(vertexCount + 1);
  let raw = new Int32Array(0);
  const fill = new Int32Array(vertexCount);
  for (let pass = 0; pass < 2; pass++) {
    for (let i = 0; i < properCount; i++) {
      const f = proper[i];
      const x = faceRanks[3 * f], y = faceRanks[3 * f + 1], z = faceRanks[3 * f + 2];
      const v = Math.max(x, y, z), a = Math.min(x, y, z), b = x + y + z - v - a;
      const end = sideStart[a + 1];
      for (let k = firstSide(a, b); k < end && hi[sorted[k]] === b; k++) {
        const g = sorted[k];
        if (face[g] === f || third[g] >= v) continue;
        if (pass === 0) {
          start[v + 1] += 1;
        } else {
          const at = 3 * fill[v]++;
          raw[at] = a; raw[at + 1] = b; raw[at + 2] = third[g];
        }
      }
    }
    if (pass === 0) {
      for (let v = 0; v < vertexCount; v++) start[v + 1] += start[v];
      fill.set(start.subarray(0, vertexCount));
      raw = new Int32Array(3 * start[vertexCount]);
    }
  }
  // P(j) is a set: sort each vertex's triples and drop repeats, compacting in place.
  let kept = 0;
  for (let v = 0; v < vertexCount; v++) {
    const from = start[v], to = start[v + 1];
    start[v] = kept;
    sortTriples(raw, from, to);
    for (let i = from; i < to; i++) {
      const t = 3 * i, u = t - 3;
      if (i > from && raw[u] === raw[t] && raw[u + 1] === raw[t + 1] && raw[u + 2] === raw[t + 2]) continue;
      raw[3 * kept] = raw[t]; raw[3 * kept + 1] = raw[t + 1]; raw[3 * kept + 2] = raw[t + 2];
      kept += 1;
    }
  }
  start[vertexCount] = kept;
  return { start, list: raw.slice(0, 3 * kept) };
}

/** Section 6 from the faces (vertex indices) and `order` (rank -> index). */
export function deriveTopology(faces: Uint32Array, order: Int32Array): Topology {
  const vertexCount = order.length;
  const rank = new Int32Array(vertexCount);
  for (let r = 0; r < vertexCount; r++) rank[order[r]] = r;
  const faceRanks = Int32Array.from(faces, (v) => rank[v]);
  const lower = lowerNeighbours(faceRanks, vertexCount);
  const neighbourStart = new Int32Array(vertexCount + 1);
  const neighbours = new Int32Array(lower.list.length);
  let count = 0;
  const keys = new Float64Array(vertexCount);
  for (let j = 0; j < vertexCount; j++) {
    neighbourStart[j] = count;
    const from = Math.max(lower.start[j], lower.start[j + 1] - MAX_NEIGHBOURS), to = lower.start[j + 1];
    const k = to - from;
    let mask = 0, bit = 1;
    for (let m = from; m < to; m++) {
      for (let n = m + 1; n < to; n++) {
        const um = lower.list[m], un = lower.list[n];
        if (contains(lower.list, lower.start[un], lower.start[un + 1], um)) mask += bit;
        bit *= 2;
      }
      neighbours[count++] = lower.list[m];
    }
    keys[j] = patternKey(k, mask);
  }
  neighbourStart[vertexCount] = count;
  const p = parallelograms(faceRanks, vertexCount);
  const ring = rings(lower, vertexCount);
  return {
    vertexCount, neighbourStart, neighbours: neighbours.slice(0, count), keys,
    candidateStart: p.start, candidates: p.list, ringStart: ring.start, ring: ring.list,
  };
}
