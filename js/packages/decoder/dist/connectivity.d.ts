export interface Connectivity {
    /** `F` faces in vertex index numbering, in output order (5.7), `a, b, c` each. */
    faces: Uint32Array;
    /** `order[rank]` is the index of the vertex of that rank (5.5). */
    order: Int32Array;
}
/** Decodes a CONN payload `bytes[start, end)` for `V` vertices and `F` faces. */
export declare function decodeConnectivity(bytes: Uint8Array, start: number, end: number, vertexCount: number, faceCount: number): Connectivity;
