import { type Topology } from "./topology.js";
export declare const STAGE_LINEAR = 0, STAGE_ROTATION = 1, STAGE_ADAPTIVE = 2;
/** Section 15.3: for each rank j, `turned[3j..3j+2]` = T(j) and `available[j] = 1`
 * where ROTATION is available, from the two previous frames `q2`, `q1`.
 * `frame(Q_2; p, r, t)` reuses what `points(j, Q_2)` computed: its x is points' x, and
 * its `x cross v` is the cross product of the chosen candidate. */
export declare function turnedOffsets(q2: Float64Array, q1: Float64Array, topology: Topology, turned: Float64Array, available: Uint8Array): void;
