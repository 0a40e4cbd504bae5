#!/usr/bin/env node
// Decodes many streams in one process, for differential fuzzing against another
// decoder (conformance/differential.py).  Input on stdin: each stream as a u32
// little-endian length and its bytes.  Output on stdout, one JSON line per stream:
// {"outcome": "decoded", "grid_sha256", "positions_sha256", "faces_sha256"} (the
// canonical blocks of conformance/README.md), {"outcome": KIND, "message"} for a
// refused stream, or {"outcome": "foreign", "message"} for any other exception.
// Besides decode(), each stream is also opened with openStream() and its last frame
// decoded, so that both entry points are exercised and must agree.
import { createHash } from "node:crypto";
import fs from "node:fs";
import { decode, MeshseqError, openStream } from "../dist/index.mjs";

const sha256 = (a) => createHash("sha256").update(new Uint8Array(a.buffer, a.byteOffset, a.byteLength)).digest("hex");

function readExactly(n) {
  const buf = Buffer.alloc(n);
  let got = 0;
  while (got < n) {
    const r = fs.readSync(0, buf, got, n - got, null);
    if (r === 0) return got === 0 ? null : buf.subarray(0, got);
    got += r;
  }
  return buf;
}

function outcome(bytes) {
  try {
    const whole = decode(bytes, { grid: true });
    const stream = openStream(bytes);
    const last = stream.frameCount - 1;
    const n = 3 * stream.vertexCount;
    if (!Buffer.from(stream.frame(last).buffer).equals(Buffer.from(whole.positions.slice(n * last).buffer))) {
      return { outcome: "foreign", message: "openStream().frame(last) differs from decode()" };
    }
    return { outcome: "decoded", grid_sha256: sha256(whole.grid), positions_sha256: sha256(whole.positions), faces_sha256: sha256(whole.faces) };
  } catch (error) {
    if (error instanceof MeshseqError) return { outcome: error.kind, message: error.message };
    return { outcome: "foreign", message: `${error?.name}: ${error?.message}` };
  }
}

for (;;) {
  const header = readExactly(4);
  if (header === null) break;
  const length = header.readUInt32LE(0);
  const bytes = readExactly(length) ?? Buffer.alloc(0);
  fs.writeSync(1, `${JSON.stringify(outcome(new Uint8Array(bytes.buffer, bytes.byteOffset, bytes.length)))}\n`);
}
