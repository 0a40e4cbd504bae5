// Decode speed in node: @meshseq/decoder on a .msq against draco3d (npm, wasm) on the
// same frames as Draco meshes, in one process.  Run by decode_speed.py, which makes
// the inputs; prints one JSON object.
//   node decode-speed.mjs STREAM.msq FRAMES.drc REPEATS
// FRAMES.drc: each frame's Draco buffer, u32 little-endian length first.  A decode is
// the whole sequence: meshseq's decode() (positions and faces), or Draco's decoding of
// every frame with its positions and faces copied out, as a viewer would.
import fs from "node:fs";
import { decode, openStream } from "@meshseq/decoder";
import draco3d from "draco3d";

const [streamPath, dracoPath, repeatArg] = process.argv.slice(2);
const repeats = Number(repeatArg ?? 5);
const stream = new Uint8Array(fs.readFileSync(streamPath));
const dracoData = fs.readFileSync(dracoPath);
const dracoFrames = [];
for (let at = 0; at < dracoData.length;) {
  const n = dracoData.readUInt32LE(at);
  dracoFrames.push(new Int8Array(dracoData.buffer, dracoData.byteOffset + at + 4, n));
  at += 4 + n;
}

// CPU seconds of this process (user + system), not wall time: on a shared machine the
// wall clock mostly measures the other processes.  Best of `repeats`.
const cpuSeconds = () => {
  const { user, system } = process.cpuUsage();
  return (user + system) / 1e6;
};
const best = (fn) => {
  let fastest = Infinity, result;
  for (let i = 0; i < repeats; i++) {
    const t0 = cpuSeconds();
    result = fn();
    fastest = Math.min(fastest, cpuSeconds() - t0);
  }
  return { seconds: fastest, result };
};

const draco = await draco3d.createDecoderModule({});
function dracoDecodeAll() {
  const decoder = new draco.Decoder();
  const out = [];
  for (const frame of dracoFrames) {
    const buffer = new draco.DecoderBuffer();
    buffer.Init(frame, frame.length);
    const mesh = new draco.Mesh();
    const status = decoder.DecodeBufferToMesh(buffer, mesh);
    if (!status.ok()) throw new Error(`draco: ${status.error_msg()}`);
    const attribute = decoder.GetAttribute(mesh, decoder.GetAttributeId(mesh, draco.POSITION));
    const values = mesh.num_points() * 3, indices = mesh.num_faces() * 3;
    const ptr = draco._malloc(Math.max(values, indices) * 4);
    decoder.GetAttributeDataArrayForAllPoints(mesh, attribute, draco.DT_FLOAT32, values * 4, ptr);
    const positions = new Float32Array(draco.HEAPF32.buffer, ptr, values).slice();
    decoder.GetTrianglesUInt32Array(mesh, indices * 4, ptr);
    const faces = new Uint32Array(draco.HEAPU32.buffer, ptr, indices).slice();
    draco._free(ptr);
    draco.destroy(mesh);
    draco.destroy(buffer);
    out.push({ positions, faces });
  }
  draco.destroy(decoder);
  return out;
}

// Warm both up once (JIT, wasm compilation), then time.
decode(stream);
dracoDecodeAll();
const ours = best(() => decode(stream));
const theirs = best(dracoDecodeAll);
// Streaming: every frame in order through one reused buffer.
const streamed = best(() => {
  const s = openStream(stream);
  const out = new Float32Array(3 * s.vertexCount);
  for (let t = 0; t < s.frameCount; t++) s.frame(t, out);
  return s;
});
const { header } = ours.result;
console.log(JSON.stringify({
  frames: header.frameCount, vertices: header.vertexCount, faces: header.faceCount,
  draco_frames: theirs.result.length, draco_vertices: theirs.result[0].positions.length / 3,
  stream_bytes: stream.length, draco_bytes: dracoData.length, repeats,
  meshseq_js_seconds: ours.seconds, meshseq_js_stream_seconds: streamed.seconds, draco3d_seconds: theirs.seconds,
}));
