import { type Header, type Meta } from "./chunks.js";
/** Frame-by-frame access to a stream: everything but the segments is decoded when the
 * stream is opened; a frame costs the frames before it in its segment, and sequential
 * frames cost one frame each.  Memory: O(V + F), whatever the frame count. */
export declare class StreamDecoder {
    readonly header: Header;
    readonly meta: Meta | null;
    /** The faces in output order (section 5.7), `a, b, c` each. */
    readonly faces: Uint32Array;
    /** `order[rank]`: the index of the vertex of that coding rank. */
    readonly order: Int32Array;
    private readonly bytes;
    private readonly segmentChunks;
    private readonly topology;
    private readonly weightTable;
    /** TOOL's R (section 14.1), or null for a stream without TOOL. */
    readonly references: number | null;
    /** Whether the stream holds ROTN (section 15.1): mode bits 4-5 give the first stage. */
    readonly rotation: boolean;
    /** Whether the residuals use section 16's adaptive coding (the stream holds RESC). */
    readonly adaptiveCoding: boolean;
    /** SHAP's mean and shapes (section 17), or null for a stream without SHAP. */
    private readonly lowRank;
    /** W(j) of every rank, aligned with the neighbour lists (empty without inter frames). */
    private readonly weights;
    private segment;
    private segmentIndex;
    constructor(bytes: Uint8Array);
    get vertexCount(): number;
    get faceCount(): number;
    get frameCount(): number;
    get times(): Float64Array;
    get fps(): number | null;
    /** The segment holding frame `t`: the one with the largest first frame `<= t`. */
    segmentOf(t: number): number;
    /** Positions of frame `t` (float32, `3 * index + axis`), into `out` if given. */
    frame(t: number, out?: Float32Array): Float32Array;
    /** Integer grid coordinates `q` of frame `t` (`3 * index + axis`), into `out` if given. */
    grid(t: number, out?: Int32Array): Int32Array;
    /** Frames `start ..` in order, each with fresh positions. */
    frames(start?: number): Generator<{
        index: number;
        time: number;
        positions: Float32Array;
    }>;
    /** Grid coordinates by rank of frame `t`, decoding forward from the current frame
     * when `t` is ahead of it in the same segment, else from `t`'s segment start. */
    private seek;
}
/** Opens a stream for frame-by-frame decoding (see `StreamDecoder`). */
export declare function openStream(bytes: Uint8Array): StreamDecoder;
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
export declare function decode(bytes: Uint8Array, options?: DecodeOptions): Decoded;
