// meshoptimizer's vertex and index codecs for bench/baselines/meshopt.py.
//   node meshopt.mjs encode-vertices IN OUT COUNT SIZE FRAMES   (IN: FRAMES raw buffers of COUNT*SIZE bytes)
//   node meshopt.mjs decode-vertices IN OUT COUNT SIZE FRAMES   (IN: FRAMES u32-length-prefixed buffers)
//   node meshopt.mjs encode-indices IN OUT COUNT                (IN: COUNT uint32 indices)
//   node meshopt.mjs decode-indices IN OUT COUNT
import { readFileSync, writeFileSync } from "node:fs";
import { MeshoptDecoder, MeshoptEncoder } from "meshoptimizer";

const [mode, input, output, ...rest] = process.argv.slice(2);
const [count, size, frames] = rest.map(Number);
const data = new Uint8Array(readFileSync(input));
await Promise.all([MeshoptEncoder.ready, MeshoptDecoder.ready]);

const parts = [];
const withLength = (bytes) => {
  const head = new Uint8Array(4);
  new DataView(head.buffer).setUint32(0, bytes.length, true);
  parts.push(head, bytes);
};

if (mode === "encode-vertices") {
  for (let f = 0; f < frames; f++) {
    const frame = data.subarray(f * count * size, (f + 1) * count * size);
    withLength(MeshoptEncoder.encodeVertexBuffer(frame, count, size));
  }
} else if (mode === "decode-vertices") {
  const view = new DataView(data.buffer, data.byteOffset, data.byteLength);
  let offset = 0;
  for (let f = 0; f < frames; f++) {
    const length = view.getUint32(offset, true);
    const source = data.subarray(offset + 4, offset + 4 + length);
    offset += 4 + length;
    const target = new Uint8Array(count * size);
    MeshoptDecoder.decodeVertexBuffer(target, count, size, source);
    parts.push(target);
  }
} else if (mode === "encode-indices") {
  parts.push(MeshoptEncoder.encodeIndexBuffer(data, count, 4));
} else if (mode === "decode-indices") {
  const target = new Uint8Array(count * 4);
  MeshoptDecoder.decodeIndexBuffer(target, count, 4, data);
  parts.push(target);
} else {
  console.error(`meshopt.mjs: unknown mode ${mode}`);
  process.exit(2);
}
writeFileSync(output, Buffer.concat(parts));
