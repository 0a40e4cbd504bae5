// The extension's rules against hand-worked values (spec/extensions/MSQ_mesh_sequence_compression).
import assert from "node:assert/strict";
import { test } from "node:test";
import { float32AtMost, sequenceRanges, submeshRange, vertexNormals } from "../src/index.js";

test("float32AtMost: the largest float32 not above x", () => {
  assert.equal(float32AtMost(0.5), 0.5); // exact
  // 0.1 rounds UP to 0.100000001490116...; the float32 below it is 0.099999994039535...
  assert.equal(float32AtMost(0.1), 0.09999999403953552);
  // 1/30 rounds DOWN to 0.0333333313465118..., which is kept
  assert.equal(float32AtMost(1 / 30), 0.03333333134651184);
  assert.equal(float32AtMost(-0.1), -0.10000000149011612);
  assert.equal(float32AtMost(0), 0);
  assert.equal(float32AtMost(-1e-46), -1.401298464324817e-45); // below -0: the least negative subnormal
});

test("sequenceRanges: first frames and key times from the stream's times", () => {
  const times = Float64Array.from([0, 0.1, 0.2, 1, 1.5]);
  const animations = [{ name: "Idle" }, {}, { name: "Walk" }];
  const ranges = sequenceRanges({ ranges: [{ frames: 3, animation: 2 }, { frames: 2, name: "Run", start: 4 }] }, times, animations);
  const fields = ({ name, clipName, animation, created, first, frames }) => ({ name, clipName, animation, created, first, frames });
  assert.deepEqual(ranges.map(fields), [
    { name: "Walk", clipName: "Walk", animation: 2, created: null, first: 0, frames: 3 },
    { name: "Run", clipName: "Run", animation: null, created: 3, first: 3, frames: 2 },
  ]);
  assert.deepEqual([...ranges[0].keys], [0, 0.09999999403953552, 0.19999998807907104]);
  assert.deepEqual([...ranges[1].keys], [4, 4.5]); // start + tau(first + k) - tau(first)
  // 0.2 was rounded down: a closing key at the float32 above 0.2 repeats the last frame
  assert.equal(ranges[0].closingKey, 0.20000000298023224);
  assert.deepEqual([...ranges[0].trackTimes], [0, 0.09999999403953552, 0.19999998807907104, 0.20000000298023224]);
  assert.deepEqual(ranges[0].trackFrames, [0, 1, 2, 2]);
  assert.equal(ranges[1].closingKey, null); // 4.5 is exact
  assert.deepEqual(ranges[1].trackFrames, [3, 4]);
});

test("sequenceRanges: unnamed animations are named as GLTFLoader names them", () => {
  const times = Float64Array.from([0, 1, 2]);
  const ranges = sequenceRanges({ ranges: [{ frames: 1, animation: 1 }, { frames: 1 }, { frames: 1 }] }, times, [{ name: "A" }, {}]);
  assert.deepEqual(ranges.map((range) => [range.name, range.clipName, range.created]),
    [[undefined, "animation_1", null], [undefined, "animation_2", 2], [undefined, "animation_3", 3]]);
});

test("sequenceRanges: invalid ranges are refused", () => {
  const times = Float64Array.from([0, 1, 2]);
  assert.throws(() => sequenceRanges({ ranges: [{ frames: 2 }] }, times), /cover 2 of the stream's 3 frames/);
  assert.throws(() => sequenceRanges({ ranges: [{ frames: 2 }, { frames: 2 }] }, times), /range 1/);
  assert.throws(() => sequenceRanges({ ranges: [{ frames: 0 }, { frames: 3 }] }, times), /range 0/);
  assert.throws(() => sequenceRanges({ ranges: [{ frames: 3, start: -1 }] }, times), /range 0: start -1/);
  assert.throws(() => sequenceRanges({ ranges: [{ frames: 3, animation: 0 }] }, times, []), /animation 0 does not exist/);
  assert.throws(() => sequenceRanges({ ranges: [{ frames: 1, animation: 0 }, { frames: 2, animation: 0 }] }, times, [{}]),
    /range 1: animation 0 does not exist or has two ranges/);
});

test("submeshRange: the table's entry, or the whole stream without a table", () => {
  const meta = { submeshes: [{ vertex_start: 0, vertex_count: 4, face_start: 0, face_count: 2 },
    { vertex_start: 4, vertex_count: 3, face_start: 2, face_count: 1 }] };
  assert.deepEqual(submeshRange({ meta, vertexCount: 7, faceCount: 3 }, 1), { vertexStart: 4, vertexCount: 3, faceStart: 2, faceCount: 1 });
  assert.deepEqual(submeshRange({ meta: null, vertexCount: 7, faceCount: 3 }, 0), { vertexStart: 0, vertexCount: 7, faceStart: 0, faceCount: 3 });
  assert.throws(() => submeshRange({ meta, vertexCount: 7, faceCount: 3 }, 2), /submesh 2/);
  assert.throws(() => submeshRange({ meta: null, vertexCount: 7, faceCount: 3 }, 1), /without a sub-mesh table/);
});

test("vertexNormals: summed face normals, normalised; (0, 0, 1) for an unused vertex", () => {
  // Two triangles of equal area folded along the x axis, (0,0,0) (1,0,0) (0,1,0) in the
  // z = 0 plane and (0,0,0) (0,0,1) (1,0,0) in the y = 0 plane; vertex 4 is in none.
  const positions = Float32Array.from([0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 5, 5, 5]);
  const indices = Uint32Array.from([0, 1, 2, 0, 3, 1]);
  const normals = vertexNormals(positions, indices);
  const half = Math.fround(Math.SQRT1_2);
  // cross((1,0,0), (0,1,0)) = (0,0,1); cross((0,0,1), (1,0,0)) = (0,1,0): equal areas
  assert.deepEqual([...normals], [0, half, half, 0, half, half, 0, 0, 1, 0, 1, 0, 0, 0, 1]);
});
