// StreamDecoder against decode() on the conformance streams: seeking in any order,
// forwards and backwards across segments, gives the frames the whole decode gives.
import assert from "node:assert/strict";
import fs from "node:fs";
import path from "node:path";
import { test } from "node:test";
import { fileURLToPath } from "node:url";
import { CorruptStreamError, decode, LimitExceededError, MeshseqError, openStream } from "../dist/index.mjs";
import { chunksOf, container } from "./streams.mjs";

const cases = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../../../../conformance/cases");
const positive = fs.readdirSync(cases).sort().filter((name) => {
  const c = JSON.parse(fs.readFileSync(path.join(cases, name, "case.json"), "utf8"));
  return c.expect === "decode";
}).map((name) => ({ name, bytes: new Uint8Array(fs.readFileSync(path.join(cases, name, `${name}.msq`))) }));

test("the conformance streams are there", () => assert.ok(positive.length >= 20));

for (const { name, bytes } of positive) {
  test(`${name}: frame(t) in shuffled order and frames() equal decode()`, () => {
    const whole = decode(bytes, { grid: true });
    const stream = openStream(bytes);
    const n = 3 * stream.vertexCount;
    const T = stream.frameCount;
    const at = (t) => whole.positions.subarray(n * t, n * (t + 1));
    // Backwards, then forwards, then every other frame: each crosses segments.
    const order = [...Array(T).keys()].reverse().concat([...Array(T).keys()], [...Array(T).keys()].filter((t) => t % 2));
    const out = new Float32Array(n);
    for (const t of order) {
      assert.deepEqual(stream.frame(t, out), at(t), `frame ${t}`);
      assert.deepEqual(stream.grid(t), whole.grid.subarray(n * t, n * (t + 1)));
    }
    const start = Math.floor(T / 2);
    const seen = [...openStream(bytes).frames(start)];
    assert.deepEqual(seen.map((f) => f.index), [...Array(T - start).keys()].map((i) => i + start));
    seen.forEach((f) => assert.deepEqual(f.positions, at(f.index)));
    assert.deepEqual(stream.faces, whole.faces);
    assert.equal(whole.positions.length, T * n);
    assert.equal(whole.times.length, T);
    assert.equal(stream.segmentOf(T - 1), stream.header.segmentStarts.length - 1);
  });
}

test("errors carry their kind and are MeshseqErrors; frame numbers are checked", () => {
  try {
    decode(new Uint8Array(0));
    assert.fail("decoded an empty stream");
  } catch (e) {
    assert.ok(e instanceof MeshseqError);
    assert.equal(e.kind, "not-a-stream");
    assert.equal(e.name, "NotAStreamError");
  }
  const stream = openStream(positive[0].bytes);
  assert.throws(() => stream.frame(stream.frameCount), RangeError);
  assert.throws(() => stream.frame(-1), RangeError);
  assert.throws(() => stream.frame(0.5), RangeError);
});

test("META nesting: 64 levels decode, 65 are a limit; brackets inside strings do not count", () => {
  const golden = positive.find((c) => c.name.startsWith("golden-grid6x6")).bytes;
  const withMeta = (text) => container(chunksOf(golden).map((c) => (c.type === "META" ? { ...c, payload: new TextEncoder().encode(text) } : c)));
  const nested = (depth) => `{"name": "deep", "x": ${"[".repeat(depth - 1)}${"]".repeat(depth - 1)}}`;
  assert.equal(decode(withMeta(nested(64))).meta.name, "deep");
  assert.throws(() => decode(withMeta(nested(65))), LimitExceededError);
  assert.equal(decode(withMeta(`{"name": "${"[{".repeat(40)}\\"${"[".repeat(40)}"}`)).meta.name.length, 121);
  assert.throws(() => decode(withMeta(`{"name": NaN}`)), CorruptStreamError);
});

test("a missing PRED key is refused when the stream is opened, if it has any inter frame", () => {
  const read = (name) => new Uint8Array(fs.readFileSync(path.join(cases, name, `${name}.msq`)));
  assert.throws(() => openStream(read("pred-missing-key")), CorruptStreamError);
  const keyFramesOnly = openStream(read("pred-missing-key-key-frames-only"));
  assert.equal(keyFramesOnly.frameCount, keyFramesOnly.header.segmentStarts.length);
  keyFramesOnly.frame(keyFramesOnly.frameCount - 1);
});
