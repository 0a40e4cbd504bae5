// The parallelogram-work limit (spec 1.1, sections 6 and 12) on streams built here from
// the spec: three vertices and F copies of the face (0, 1, 2), all fallback faces, so
// each of the three edges has m(e) = F proper faces and the work is 3 F^2, against the
// limit 16 (V + F) + 65536: F = 150 gives 67,500 <= 67,984 (decodes), F = 151 gives
// 68,403 > 68,000 (limit).
import assert from "node:assert/strict";
import { test } from "node:test";
import { decode, LimitExceededError, probabilities } from "../dist/index.mjs";
import { container, RangeEncoder } from "./streams.mjs";

const varuint = (n) => {
  const out = [];
  do { out.push((n % 128) + (n >= 128 ? 128 : 0)); n = Math.floor(n / 128); } while (n > 0);
  return out;
};
const f64 = (x) => [...new Uint8Array(Float64Array.of(x).buffer)];

function stream(faceCount) {
  const head = [...varuint(3), ...varuint(faceCount), ...varuint(1), 12, ...f64(0), ...f64(0), ...f64(0), ...f64(1),
    0, ...f64(30), ...varuint(0)];
  // CONN: flags 0; COMPONENT decision 0 (no valence-coded component, R = 0); then F
  // fallback faces of three ranks of wV = bitlength(2) = 2 direct bits each.
  const conn = new RangeEncoder();
  conn.bit(probabilities(1), 0, 0);
  for (let f = 0; f < faceCount; f++) for (const rank of [0, 1, 2]) conn.direct(rank, 2);
  // SEGM: one key frame of zero residuals.  The ZERO context m of rank 0 (no neighbour)
  // is 9 * 5 + 0 = 45; ranks 1 and 2 have neighbours with S = 0: m = 0.
  const segm = new RangeEncoder();
  const intra = probabilities(2699);
  for (const m of [45, 0, 0]) for (let axis = 0; axis < 3; axis++) segm.bit(intra, m, 0);
  const bytes = (xs) => Uint8Array.from(xs);
  return container([
    { type: "HEAD", payload: bytes(head) },
    { type: "CONN", payload: bytes([0, ...conn.finish()]) },
    { type: "PRED", payload: bytes([12, 0]) },
    { type: "FIDX", payload: bytes([1, 0]) },
    { type: "SEGM", payload: bytes([0, 1, ...segm.finish()]) },
  ]);
}

test("parallelogram work at the limit decodes", () => {
  const { faces, positions } = decode(stream(150));
  assert.equal(faces.length, 3 * 150);
  assert.deepEqual([...faces.subarray(0, 6)], [0, 1, 2, 0, 1, 2]);
  assert.deepEqual([...positions], Array(9).fill(0));
});

test("parallelogram work one face past the limit is a limit", () => {
  assert.throws(() => decode(stream(151)), LimitExceededError);
});
