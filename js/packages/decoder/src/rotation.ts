// Section 15 (1.2): the rotation-aware first stage's ring rotations, exact on float64
// integers (every value stays below 2^53: section 15.4).

import { floorDiv } from "./exact.js";
import { MAX_RING, type Topology } from "./topology.js";

export const STAGE_LINEAR = 0, STAGE_ROTATION = 1, STAGE_ADAPTIVE = 2;
const FRAME_BITS = 14;

/** `SCALE[bitlength(g)]` is `2^-s` for norm's `s = bitlength(g) - FRAME_BITS` (15.2),
 * `g` below 2^32. */
const SCALE = Float64Array.from({ length: 33 }, (_, bits) => 2 ** (FRAME_BITS - bits));

/** The largest s with s * s <= n. */
function isqrt(n: number): number {
  let s = Math.floor(Math.sqrt(n));
  while (s * s > n) s--;
  while ((s + 1) * (s + 1) <= n) s++;
  return s;
}

function rdiv(a: number, b: number): number {
  return floorDiv(2 * a + b, 2 * b);
}

/** v (3 entries at `o`) times a power of two so that its largest |component| has
 * FRAME_BITS bits; false if v is zero.  Every v normalised is a difference of grid
 * coordinates (at most 2^31) or a cross product of normalised vectors (below 2^29), so
 * its components' magnitudes are below 2^32: their bitwise or, as an unsigned 32-bit
 * pattern, has the bit length of the largest (without the branches of a maximum, whose
 * outcome is unpredictable).  `v_i * 2^-s` is exact, and its floor is `v_i >> s` for
 * `s > 0` (also for negative `v_i`). */
function normalise(v: Float64Array, o: number): boolean {
  const x = v[o], y = v[o + 1], z = v[o + 2];
  const bits = 32 - Math.clz32(Math.abs(x) | Math.abs(y) | Math.abs(z));
  if (bits === 0) return false;
  const scale = SCALE[bits];
  v[o] = Math.floor(x * scale); v[o + 1] = Math.floor(y * scale); v[o + 2] = Math.floor(z * scale);
  return true;
}

function cross(a: Float64Array, ao: number, b: Float64Array, bo: number, out: Float64Array, oo: number): void {
  const x = a[ao + 1] * b[bo + 2] - a[ao + 2] * b[bo + 1];
  const y = a[ao + 2] * b[bo] - a[ao] * b[bo + 2];
  const z = a[ao] * b[bo + 1] - a[ao + 1] * b[bo];
  out[oo] = x; out[oo + 1] = y; out[oo + 2] = z;
}

function difference(p: Float64Array, u: number, v: number, out: Float64Array, o: number): void {
  out[o] = p[u] - p[v]; out[o + 1] = p[u + 1] - p[v + 1]; out[o + 2] = p[u + 2] - p[v + 2];
}

/** Completes a frame whose row x (entries 0..2 of `f`) is normalised and whose `x cross v`
 * is at 6..8: z = norm(x cross v), y = norm(z cross x) at 3..5, the lengths at 9..11;
 * false if z or y is zero. */
function complete(f: Float64Array): boolean {
  if (!normalise(f, 6)) return false;
  cross(f, 6, f, 0, f, 3);
  if (!normalise(f, 3)) return false;
  for (let i = 0; i < 3; i++) {
    const o = 3 * i;
    f[9 + i] = isqrt(f[o] * f[o] + f[o + 1] * f[o + 1] + f[o + 2] * f[o + 2]);
  }
  return true;
}

/** `frame(X; p, r, t)` of 15.2 into `f` (rows x, y, z at 0..8, lengths at 9..11), for
 * the points at offsets `p`, `r`, `t` of `X`; v is held in the y row until z is known. */
function frame(X: Float64Array, p: number, r: number, t: number, f: Float64Array): boolean {
  difference(X, r, p, f, 0);
  difference(X, t, p, f, 3);
  if (!normalise(f, 0) || !normalise(f, 3)) return false;
  cross(f, 0, f, 3, f, 6);
  return complete(f);
}

/** Section 15.3: for each rank j, `turned[3j..3j+2]` = T(j) and `available[j] = 1`
 * where ROTATION is available, from the two previous frames `q2`, `q1`.
 * `frame(Q_2; p, r, t)` reuses what `points(j, Q_2)` computed: its x is points' x, and
 * its `x cross v` is the cross product of the chosen candidate. */
export function turnedOffsets(q2: Float64Array, q1: Float64Array, topology: Topology,
  turned: Float64Array, available: Uint8Array): void {
  const { ringStart, ring, neighbourStart, neighbours, vertexCount } = topology;
  const points = new Float64Array(3 * MAX_RING); // Q_2 of the ring's members
  const v = new Float64Array(3), c = new Float64Array(3);
  const fa = new Float64Array(12), fb = new Float64Array(12);
  for (let j = 0; j < vertexCount; j++) {
    available[j] = 0;
    const from = neighbourStart[j], k = neighbourStart[j + 1] - from;
    const rFrom = ringStart[j], rk = ringStart[j + 1] - rFrom;
    if (k === 0 || rk < 3) continue;
    for (let i = 0; i < rk; i++) {
      const u = 3 * ring[rFrom + i];
      points[3 * i] = q2[u]; points[3 * i + 1] = q2[u + 1]; points[3 * i + 2] = q2[u + 2];
    }
    let best = 0, pa = -1, pb = -1;
    for (let a = 0; a < 3 * rk; a += 3) {
      const ax = points[a], ay = points[a + 1], az = points[a + 2];
      for (let b = a + 3; b < 3 * rk; b += 3) {
        const d = Math.abs(points[b] - ax) + Math.abs(points[b + 1] - ay) + Math.abs(points[b + 2] - az);
        if (d > best) { best = d; pa = a; pb = b; }
      }
    }
    if (pa < 0) continue;
    difference(points, pb, pa, fa, 0);
    normalise(fa, 0);
    best = 0;
    let pc = -1;
    for (let i = 0; i < 3 * rk; i += 3) {
      if (i === pa || i === pb) continue;
      difference(points, i, pa, v, 0);
      if (!normalise(v, 0)) continue;
      cross(fa, 0, v, 0, c, 0);
      const d = Math.abs(c[0]) + Math.abs(c[1]) + Math.abs(c[2]);
      if (d > best) { best = d; pc = i; fa[6] = c[0]; fa[7] = c[1]; fa[8] = c[2]; }
    }
    if (pc < 0) continue;
    const p = 3 * ring[rFrom + pa / 3], r = 3 * ring[rFrom + pb / 3], t = 3 * ring[rFrom + pc / 3];
    if (!complete(fa) || !frame(q1, p, r, t, fb)) continue;
    available[j] = 1;
    const o = 3 * j;
    let d0 = k * q1[o], d1 = k * q1[o + 1], d2 = k * q1[o + 2];
    for (let n = from; n < from + k; n++) {
      const u = 3 * neighbours[n];
      d0 -= q1[u]; d1 -= q1[u + 1]; d2 -= q1[u + 2];
    }
    turned[o] = 0; turned[o + 1] = 0; turned[o + 2] = 0;
    for (let i = 0; i < 3; i++) {
      const s = rdiv(d0 * fa[3 * i] + d1 * fa[3 * i + 1] + d2 * fa[3 * i + 2], fa[9 + i]);
      for (let a = 0; a < 3; a++) turned[o + a] += rdiv(s * fb[3 * i + a], fb[9 + i]);
    }
  }
}
