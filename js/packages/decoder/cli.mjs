#!/usr/bin/env node
// meshseq-decode IN OUT: decodes the stream IN and writes the conformance suite's
// canonical layout (conformance/README.md) to OUT: u32 T, V, F; the i32 grid
// coordinates, the f32 positions (T x V x 3 each, frame-major, vertex index order);
// the u32 faces.  A refused stream gives one line on stderr, "meshseq-decode: KIND:
// message", exit status 1, and no OUT.
import fs from "node:fs";
import path from "node:path";
import { decode, MeshseqError } from "./dist/index.mjs";

const [input, output] = process.argv.slice(2);
if (!input || !output || process.argv.length !== 4) {
  console.error("usage: meshseq-decode IN.msq OUT.bin");
  process.exit(2);
}

let decoded;
try {
  decoded = decode(new Uint8Array(fs.readFileSync(input)), { grid: true });
} catch (error) {
  if (!(error instanceof MeshseqError)) throw error;
  console.error(`meshseq-decode: ${error.kind}: ${error.message}`);
  process.exit(1);
}
const { header, grid, positions, faces } = decoded;
const counts = Uint32Array.of(header.frameCount, header.vertexCount, header.faceCount);
const blocks = [counts, grid, positions, faces].map((a) => Buffer.from(a.buffer, a.byteOffset, a.byteLength));
if (new Uint8Array(Uint16Array.of(1).buffer)[0] !== 1) throw new Error("the canonical layout is little-endian; this machine is not");
// Written beside OUT and renamed into place, so a failed write leaves no partial OUT.
const partial = path.join(path.dirname(output), `.${path.basename(output)}.partial-${process.pid}`);
try {
  fs.writeFileSync(partial, Buffer.concat(blocks));
  fs.renameSync(partial, output);
} catch (error) {
  fs.rmSync(partial, { force: true });
  console.error(`meshseq-decode: cannot write ${output}: ${error.message}`);
  process.exit(1);
}
