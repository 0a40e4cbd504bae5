import { type SegmentHeader, type ShapeHeader, type WeightTable } from "./chunks.js";
import type { Topology } from "./topology.js";
/** Per-rank weights W(j), aligned with the topology's neighbour lists. */
export declare function resolveWeights(topology: Topology, table: WeightTable): Int32Array;
/** A decoded SHAP chunk (17.1): its header, the mean M and the shapes S_k by rank. */
export interface LowRank {
    header: ShapeHeader;
    mean: Float64Array;
    shapes: Float64Array[];
}
/** 17.1: the K + 1 fields of SHAP's range-coded string, each decoded as a key frame. */
export declare function decodeLowRank(bytes: Uint8Array, header: ShapeHeader, topology: Topology): LowRank;
/** Decodes the frames of one segment in order; holds O(V) state, times R frames of
 * grid coordinates for a stream with TOOL (section 14.4). */
export declare class SegmentDecoder {
    readonly header: SegmentHeader;
    /** The last min(R, decoded) frames of the segment, newest first, `3 * rank + axis`. */
    private history;
    private readonly references;
    /** Frames of the segment decoded so far (0 before the key frame). */
    decoded: number;
    private readonly topology;
    private readonly weights;
    private readonly weightShift;
    private readonly rc;
    /** Section 16's coding (RESC): two-rate tables and the history H, G (3 per rank). */
    private readonly adaptive;
    private readonly layout;
    private readonly pIntra;
    private readonly pInter;
    private readonly tIntra;
    private readonly tInter;
    /** The tables of the frame being decoded: `P_INTRA` or `P_INTER`. */
    private P;
    private two;
    private readonly H;
    private readonly G;
    private r;
    private rPrev;
    /** `sp = sign(U)` of every component (8.2).  An inter frame's `prev` is the previous
     * inter frame's residuals, so its `U`, the sum of `prev` over N(j), is that frame's `T`
     * of the same component: kept as each component is decoded (0 until the first inter
     * frame, whose `prev` is 0), instead of summing `prev` again. */
    private readonly sp;
    private e;
    private ePrev;
    private readonly m;
    private readonly lowRank;
    private readonly lowRankBase;
    /** Section 15: turned offsets, availability and the adaptive choice's errors. */
    private readonly turned;
    private readonly available;
    private readonly missLin;
    private readonly missRot;
    constructor(bytes: Uint8Array, header: SegmentHeader, topology: Topology, weightBits: number, weights: Int32Array, references: number, lowRank?: LowRank | null, what?: string, adaptive?: boolean);
    /** Grid coordinates by rank of the frame last decoded, `3 * rank + axis`. */
    get q(): Float64Array;
    /** Decodes the segment's next frame into `q`. */
    next(): void;
    /** `count` key frames in a row (17.1: SHAP's fields), each a copy. */
    keyFields(count: number): Float64Array[];
    /** 17.2: the low-rank base of frame `t` into `lowRankBase`.  The sum of K products of
     * at most 2^16 x 2^30 stays below 2^50: exact in float64. */
    private computeLowRankBase;
    /** 8.3 `residuals(INTRA, prev = 0)` into `this.r`, with the contexts of 8.2, for a key
     * frame (inter frames fuse it with their reconstruction, `inter`).  A key frame is its
     * segment's first (or a field of SHAP, which has no inter frames), so `rPrev`, `sp` and
     * the history H, G (16.3) are still zero.  The sums of the three axes are taken in one
     * pass over N(j). */
    private residuals;
    /** Component `idx` (`3 * rank + axis`) of the frame's residuals: the contexts of 8.2
     * from its sums `S`, `T`, `p = prev[idx]` and `sp[idx]` (and 16.3's `h`, `g` from the
     * history), and `decode_component` (8.3, or 16.4 with RESC) with the frame's tables
     * `P`, `two`.  The zero flag needs only `m` and `h`; the other contexts are computed
     * when it is 1.  Few arguments: V8 passes each one tagged, and this runs 3 V times a
     * frame. */
    private contextual;
    /** Section 9. */
    private intra;
    private parallelogram;
    /** The same with BigInt, for more candidates than float64 sums hold exactly. */
    private parallelogramBig;
    /** An inter frame: its residuals (section 8, kind INTER, prev = the previous frame's)
     * and section 10 from the base of section 14.3 (the previous frame without TOOL), for
     * the inter frame with index `i` in the header's mode lists.  One pass over the ranks:
     * rank j's residuals need only earlier ranks' residuals, and its reconstruction only
     * its own residual and earlier ranks' motion and errors, so each neighbour list is
     * read once for the contexts of 8.2 and the sums of section 10 together (the bits are
     * read in the same rank order as by `residuals`). */
    private inter;
    /** `e = ehat + r; m = mhat + e; q_t = base + m` for one component, the base being
     * the reference frame or the extrapolation `2 base - older` (section 14.3). */
    private reconstruct;
}
