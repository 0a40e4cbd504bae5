export declare const MAGIC: number[];
export declare const MAX_CHUNKS: number;
/** One chunk's payload: `bytes.subarray(start, end)` of the stream. */
export interface Chunk {
    type: string;
    start: number;
    end: number;
}
export interface Container {
    major: number;
    minor: number;
    head: Chunk;
    conn: Chunk;
    pred: Chunk;
    fidx: Chunk;
    /** TOOL (section 14.1, version 1.1), if present. */
    tool: Chunk | null;
    /** RESC (section 16.1, version 1.2), if present. */
    resc: Chunk | null;
    /** SHAP (section 17.1, version 1.2), if present. */
    shap: Chunk | null;
    /** ROTN (section 15.1, version 1.2), if present. */
    rotn: Chunk | null;
    meta: Chunk | null;
    /** The SEGM chunks in table order, which is frame order. */
    segments: Chunk[];
}
/** Parses and checks the container: magic, version, table, CRCs, payload layout and
 * the chunk set of section 3.  Unknown optional chunks are skipped. */
export declare function parseContainer(bytes: Uint8Array): Container;
