export declare const MAX_NEIGHBOURS = 8;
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
export declare const MAX_RING = 8;
/** Section 6 from the faces (vertex indices) and `order` (rank -> index). */
export declare function deriveTopology(faces: Uint32Array, order: Int32Array): Topology;
