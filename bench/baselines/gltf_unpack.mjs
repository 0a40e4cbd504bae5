// Undo EXT_/KHR_meshopt_compression in a .glb so a plain glTF reader can load it.
//   node gltf_unpack.mjs IN.glb OUT.glb
// Every buffer view is copied (decoded where compressed) into one new binary buffer;
// the extension is dropped from the asset.  Everything else is kept as it is.
import { readFileSync, writeFileSync } from "node:fs";
import { MeshoptDecoder } from "meshoptimizer";

const EXTENSIONS = ["EXT_meshopt_compression", "KHR_meshopt_compression"];
const [input, output] = process.argv.slice(2);
const glb = readFileSync(input);
const fail = (message) => { console.error(`gltf_unpack: ${input}: ${message}`); process.exit(1); };
if (glb.readUInt32LE(0) !== 0x46546c67) fail("not a .glb file");

let offset = 12, json = null, bin = null;
while (offset + 8 <= glb.length) {
  const length = glb.readUInt32LE(offset), type = glb.readUInt32LE(offset + 4);
  const body = glb.subarray(offset + 8, offset + 8 + length);
  if (type === 0x4e4f534a) json = JSON.parse(body.toString("utf8"));
  else if (type === 0x004e4942) bin = body;
  offset += 8 + length;
}
if (!json) fail("no JSON chunk");
await MeshoptDecoder.ready;

const pieces = [];
let size = 0;
for (const view of json.bufferViews || []) {
  const ext = EXTENSIONS.map((e) => view.extensions?.[e]).find(Boolean);
  let data;
  if (ext) {
    if (ext.buffer !== 0 || !bin) fail("compressed data outside the binary chunk");
    const source = new Uint8Array(bin.buffer, bin.byteOffset + (ext.byteOffset || 0), ext.byteLength);
    data = new Uint8Array(ext.count * ext.byteStride);
    MeshoptDecoder.decodeGltfBuffer(data, ext.count, ext.byteStride, source, ext.mode, ext.filter);
    delete view.extensions[EXTENSIONS.find((e) => view.extensions[e])];
  } else {
    if (view.buffer !== 0 || !bin) fail("buffer view outside the binary chunk");
    data = bin.subarray(view.byteOffset || 0, (view.byteOffset || 0) + view.byteLength);
  }
  const padding = (4 - (size % 4)) % 4;
  if (padding) { pieces.push(new Uint8Array(padding)); size += padding; }
  view.buffer = 0;
  view.byteOffset = size;
  view.byteLength = data.length;
  pieces.push(data);
  size += data.length;
}
json.buffers = [{ byteLength: size }];
for (const key of ["extensionsUsed", "extensionsRequired"]) {
  if (json[key]) json[key] = json[key].filter((e) => !EXTENSIONS.includes(e));
}

const pad = (buffer, fill) => Buffer.concat([buffer, Buffer.alloc((4 - (buffer.length % 4)) % 4, fill)]);
const jsonChunk = pad(Buffer.from(JSON.stringify(json), "utf8"), 0x20);
const binChunk = pad(Buffer.concat(pieces.map((p) => Buffer.from(p.buffer, p.byteOffset, p.byteLength))), 0);
const chunk = (type, body) => {
  const head = Buffer.alloc(8);
  head.writeUInt32LE(body.length, 0);
  head.writeUInt32LE(type, 4);
  return Buffer.concat([head, body]);
};
const header = Buffer.alloc(12);
header.writeUInt32LE(0x46546c67, 0);
header.writeUInt32LE(2, 4);
header.writeUInt32LE(12 + 8 + jsonChunk.length + 8 + binChunk.length, 8);
writeFileSync(output, Buffer.concat([header, chunk(0x4e4f534a, jsonChunk), chunk(0x004e4942, binChunk)]));
