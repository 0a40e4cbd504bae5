// What the MSQ_mesh_sequence_compression spec (revision 2, "Decoding") defines on top of
// a decoded stream: the sub-mesh ranges, the ranges' key times and the vertex normals.

export const EXTENSION_NAME = "MSQ_mesh_sequence_compression";

/**
 * Vertex and face range of sub-mesh `index` of a decoded stream (`meta`, vertex and face
 * counts); the whole stream when it has no sub-mesh table (then `index` must be 0).
 */
export function submeshRange({ meta, vertexCount, faceCount }, index) {
  const table = meta?.submeshes ?? [];
  if (table.length === 0) {
    if (index !== 0) throw new Error(`${EXTENSION_NAME}: submesh ${index} of a stream without a sub-mesh table`);
    return { vertexStart: 0, vertexCount, faceStart: 0, faceCount };
  }
  const entry = table[index];
  if (!entry) throw new Error(`${EXTENSION_NAME}: submesh ${index} is not in the stream's table of ${table.length}`);
  return { vertexStart: entry.vertex_start, vertexCount: entry.vertex_count, faceStart: entry.face_start, faceCount: entry.face_count };
}

/**
 * Frame `t` of a sub-mesh's vertices: a view into whole-stream `positions` (T x V x 3,
 * frame-major, as `decode` returns them) of `part` (from `submeshRange`).
 */
export function partFrame(positions, vertexCount, part, t) {
  const start = 3 * (t * vertexCount + part.vertexStart);
  return positions.subarray(start, start + 3 * part.vertexCount);
}

/**
 * The ranges of a sequence definition, checked to tile the stream's `times`, each with its
 * first frame and its key times (spec, Decoding: Animations): `keys[k]` for frame
 * `first + k` is the largest float32 not above `start + tau(first + k) - tau(first)`; when
 * the last one was rounded down, `closingKey` is the float32 just above its exact value
 * (a key that repeats the last frame, so that the animation's duration covers it), else
 * null.  `trackTimes` and `trackFrames` are the keys of the range's weights tracks and the
 * stream frame each one shows.
 *
 * A range plays in the document's `animation`, or in an animation the loader appends
 * after the document's (`created`: its index, in range order) with the range's `name`
 * (none if it has none).  `clipName` is what three.js's GLTFLoader calls that animation
 * (its name, else `animation_<index>`).
 * @param {{ranges: {frames: number, animation?: number, name?: string, start?: number}[]}} sequence
 * @param {Float64Array} times the stream's frame times tau
 * @param {{name?: string}[]} [animations] the document's animations
 */
export function sequenceRanges(sequence, times, animations = []) {
  let first = 0;
  let created = animations.length;
  const claimed = new Set();
  const ranges = sequence.ranges.map((range, r) => {
    const { frames, start = 0 } = range;
    const where = `${EXTENSION_NAME}: range ${r}`;
    if (!Number.isInteger(frames) || frames < 1 || first + frames > times.length) {
      throw new Error(`${where} (${frames} frames from frame ${first}) does not fit the stream's ${times.length} frames`);
    }
    if (!Number.isFinite(start) || start < 0) throw new Error(`${where}: start ${start} is not a time >= 0`);
    const own = range.animation !== undefined;
    if (own && (!animations[range.animation] || claimed.has(range.animation))) {
      throw new Error(`${where}: animation ${range.animation} does not exist or has two ranges`);
    }
    if (own) claimed.add(range.animation);
    const index = own ? range.animation : created++;
    const name = own ? animations[index].name : range.name;
    const exact = (k) => start + times[first + k] - times[first];
    const keys = new Float32Array(frames);
    for (let k = 0; k < frames; k++) keys[k] = float32AtMost(exact(k));
    const last = exact(frames - 1);
    const closingKey = keys[frames - 1] < last ? -float32AtMost(-last) : null;
    const trackTimes = closingKey === null ? keys : Float32Array.of(...keys, closingKey);
    const trackFrames = Array.from(trackTimes, (_, k) => first + Math.min(k, frames - 1));
    const result = {
      animation: own ? index : null, created: own ? null : index, name, clipName: name || `animation_${index}`,
      first, frames, keys, closingKey, trackTimes, trackFrames,
    };
    first += frames;
    return result;
  });
  if (first !== times.length) throw new Error(`${EXTENSION_NAME}: the ranges cover ${first} of the stream's ${times.length} frames`);
  return ranges;
}

const scratch = new DataView(new ArrayBuffer(4));

/** The largest float32 value not above `x` (its negation of `-x` is the least not below). */
export function float32AtMost(x) {
  const nearest = Math.fround(x);
  if (nearest <= x) return nearest;
  if (nearest === 0) return -1.401298464324817e-45; // x in (-2^-150, 0): the float32 below is -2^-149
  scratch.setFloat32(0, nearest);
  scratch.setInt32(0, scratch.getInt32(0) + (nearest > 0 ? -1 : 1));
  return scratch.getFloat32(0);
}

/**
 * Vertex normals of one frame (spec, Decoding 4): per vertex the sum of the unnormalised
 * face normals cross(b - a, c - a) of its triangles, normalised; (0, 0, 1) where the sum
 * is zero.  `positions` (V*3) and `indices` (F*3) are the primitive's own; writes `out`.
 */
export function vertexNormals(positions, indices, out = new Float32Array(positions.length)) {
  const sums = new Float64Array(positions.length);
  for (let f = 0; f < indices.length; f += 3) {
    const a = 3 * indices[f];
    const b = 3 * indices[f + 1];
    const c = 3 * indices[f + 2];
    const ux = positions[b] - positions[a], uy = positions[b + 1] - positions[a + 1], uz = positions[b + 2] - positions[a + 2];
    const vx = positions[c] - positions[a], vy = positions[c + 1] - positions[a + 1], vz = positions[c + 2] - positions[a + 2];
    const nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
    sums[a] += nx; sums[a + 1] += ny; sums[a + 2] += nz;
    sums[b] += nx; sums[b + 1] += ny; sums[b + 2] += nz;
    sums[c] += nx; sums[c + 1] += ny; sums[c + 2] += nz;
  }
  for (let v = 0; v < sums.length; v += 3) {
    const length = Math.hypot(sums[v], sums[v + 1], sums[v + 2]);
    if (length === 0) {
      out[v] = 0; out[v + 1] = 0; out[v + 2] = 1;
    } else {
      out[v] = sums[v] / length; out[v + 1] = sums[v + 1] / length; out[v + 2] = sums[v + 2] / length;
    }
  }
  return out;
}
