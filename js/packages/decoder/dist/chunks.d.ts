import type { Chunk } from "./container.js";
export declare const MAX_VERTICES: number;
export declare const MAX_FACES: number;
export declare const MAX_FRAMES: number;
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
export declare function parseHead(bytes: Uint8Array, chunk: Chunk, major: number, minor: number): Header;
/** The times `t / fps` of a uniform-time header, allocated only after section 12's
 * limits have been checked (HEAD may announce 2^24 frames). */
export declare function uniformTimes(header: Header): void;
/** FIDX (3.4): the first frame of each segment. */
export declare function parseFidx(bytes: Uint8Array, chunk: Chunk, frameCount: number): number[];
/** PRED (3.3): the first-stage weights of each pattern key `k * 2^28 + mask`. */
export interface WeightTable {
    weightBits: number;
    /** Weights by pattern key; a key is at most 8 * 2^28 + 2^28 - 1, past 2^31, so keys
     * are built with multiplication, not `<<`. */
    weights: Map<number, Int32Array>;
}
export declare function patternKey(k: number, mask: number): number;
export declare function parsePred(bytes: Uint8Array, chunk: Chunk, vertexCount: number): WeightTable;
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
/** Arrays and objects may nest at most this deep in META (the top-level object is depth 1). */
export declare const MAX_META_DEPTH = 64;
export declare function parseMeta(bytes: Uint8Array, chunk: Chunk, vertexCount: number, faceCount: number): Meta;
/** TOOL (14.1): R, the most frames back an inter frame's base may lie. */
export declare function parseTool(bytes: Uint8Array, chunk: Chunk): number;
/** RESC (16.1): its payload is empty. */
export declare function parseResc(chunk: Chunk): void;
/** Base kinds of section 14.3, and 17.2's low-rank base. */
export declare const BASE_PREVIOUS = 0, BASE_REFERENCE = 1, BASE_EXTRAPOLATION = 2, BASE_LOW_RANK = 3;
/** SHAP (17.1) before its range-coded string: K, F, G and the weights `w[t * K + k]`. */
export interface ShapeHeader {
    shapeCount: number;
    shapeBits: number;
    weightBits: number;
    weights: Float64Array;
    codedStart: number;
    codedEnd: number;
}
export declare function parseShapeHeader(bytes: Uint8Array, chunk: Chunk, frameCount: number): ShapeHeader;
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
export declare function parseSegmentHeader(bytes: Uint8Array, chunk: Chunk, firstFrame: number, frameCount: number, index: number, references: number | null, lowRank?: boolean, rotation?: boolean): SegmentHeader;
