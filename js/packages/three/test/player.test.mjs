// MSQPlayer's clock and frame choice against a stand-in stream whose frame t has every
// coordinate equal to t (so the position buffer says which frame is shown).
import assert from "node:assert/strict";
import { test } from "node:test";
import { BufferAttribute, BufferGeometry } from "three";
import { MSQPlayer } from "../src/player.js";

function fakeStream(times, vertexCount = 3) {
  const decoded = [];
  return {
    decoded,
    vertexCount,
    frameCount: times.length,
    times: Float64Array.from(times),
    meta: null,
    faces: Uint32Array.from([0, 1, 2]),
    frame(t, out) {
      decoded.push(t);
      out.fill(t);
      return out;
    },
  };
}

const shown = (player) => player.positions[0];

test("seek shows the last frame whose key time is not after the time", () => {
  const player = new MSQPlayer(fakeStream([0, 0.5, 1, 1.5]));
  for (const [seconds, frame] of [[0, 0], [0.49, 0], [0.5, 1], [1.2, 2], [1.5, 3], [9, 3], [-1, 0]]) {
    player.seek(seconds);
    assert.equal(shown(player), frame, `at ${seconds} s`);
    assert.equal(player.frame, frame);
  }
});

test("a frame already shown is not decoded again", () => {
  const stream = fakeStream([0, 1, 2]);
  const player = new MSQPlayer(stream);
  player.seek(0.2);
  player.seek(0.7);
  player.seek(1.1);
  assert.deepEqual(stream.decoded, [0, 1]);
});

test("update advances only while playing, and loops over the range", () => {
  const player = new MSQPlayer(fakeStream([0, 1, 2, 3]));
  player.update(1.5);
  assert.equal(shown(player), 0); // paused
  player.play();
  player.update(1.5);
  assert.equal(shown(player), 1);
  player.update(1);
  assert.equal(shown(player), 2);
  player.update(1); // 3.5 s wraps to 0.5 s (duration 3 s)
  assert.equal(player.time, 0.5);
  assert.equal(shown(player), 0);
  player.pause();
  player.update(2);
  assert.equal(shown(player), 0);
});

test("without loop, playing stops on the last frame", () => {
  const player = new MSQPlayer(fakeStream([0, 1, 2]), { loop: false });
  player.play();
  player.update(5);
  assert.equal(shown(player), 2);
  assert.equal(player.playing, false);
});

test("ranges: each plays its own frames on its own times", () => {
  const stream = fakeStream([0, 1, 2, 10, 11]);
  const player = new MSQPlayer(stream, { ranges: [{ frames: 3, name: "Walk" }, { frames: 2, name: "Run", start: 5 }] });
  assert.deepEqual(player.ranges.map((range) => range.clipName), ["Walk", "Run"]);
  player.select(1);
  assert.equal(shown(player), 3); // the range's first frame, at its start
  assert.equal(player.start, 5);
  player.seek(6);
  assert.equal(shown(player), 4);
  player.seek(0);
  assert.equal(shown(player), 3); // before the range: its first frame
  assert.throws(() => player.select(2), /no range 2/);
});

test("attached geometries view the one frame buffer; normals follow the frame", () => {
  const stream = fakeStream([0, 1], 4);
  stream.frame = (t, out) => {
    // frame 0: a triangle in the z = 0 plane; frame 1: the same triangle turned into x = 0
    out.set(t === 0 ? [0, 0, 0, 1, 0, 0, 0, 1, 0, 9, 9, 9] : [0, 0, 0, 0, 1, 0, 0, 0, 1, 9, 9, 9]);
    return out;
  };
  const player = new MSQPlayer(stream);
  const geometry = new BufferGeometry();
  geometry.setIndex(new BufferAttribute(Uint16Array.from([0, 1, 2]), 1));
  geometry.setAttribute("normal", new BufferAttribute(new Float32Array(9), 3));
  player.attach(geometry, { firstVertex: 0, vertexCount: 3 });
  assert.equal(geometry.attributes.position.array.buffer, player.positions.buffer);
  assert.deepEqual([...geometry.attributes.normal.array], [0, 0, 1, 0, 0, 1, 0, 0, 1]);
  player.seek(1);
  assert.deepEqual([...geometry.attributes.position.array], [0, 0, 0, 0, 1, 0, 0, 0, 1]);
  assert.deepEqual([...geometry.attributes.normal.array], [1, 0, 0, 1, 0, 0, 1, 0, 0]);
});
