// GLTFLoader plugin for MSQ_mesh_sequence_compression.
//
// three.js 0.187 has no per-accessor hook, so the plugin wraps `loadMesh`: for a mesh
// whose primitives carry the extension it lets the parser build the mesh as usual
// (materials, other attributes, names, extras), decodes the primitive's stream (once per
// stream, shared by every primitive that names it) and fills the geometry from it.
//
// mode "morph" (default): POSITION = frame 0, one morph target per later frame, the
//   indices; the file's weights animation then plays through AnimationMixer like any
//   morph animation.  The targets are stored ABSOLUTE (geometry.morphTargetsRelative =
//   false: three.js blends (1 - sum w) * base + sum w * target), which plays the same
//   frames as glTF's relative targets but with weight 1 shows frame t bit-exactly,
//   rather than frame 0 + (frame t - frame 0) rounded twice.
// mode "stream": POSITION is a view of an MSQPlayer's one frame buffer (no morph
//   targets); gltf.userData.msqPlayers holds one player per stream.
import { BufferAttribute } from "three";
import { decode, openStream } from "@meshseq/decoder";
import { MSQPlayer } from "./player.js";

export const EXTENSION_NAME = "MSQ_mesh_sequence_compression";

/** Decode in this thread (the default `decode` option). */
const decodeHere = async (bytes) => decode(bytes);

export class MSQPlugin {
  /**
   * @param {import("three/addons/loaders/GLTFLoader.js").GLTFParser} parser
   * @param {{mode?: "morph" | "stream", decode?: (bytes: Uint8Array) => Promise<object>}} [options]
   *   `decode` replaces the in-thread decoder, e.g. with `workerDecoder()` (morph mode).
   */
  constructor(parser, { mode = "morph", decode = decodeHere } = {}) {
    if (mode !== "morph" && mode !== "stream") throw new Error(`MSQPlugin: unknown mode ${mode}`);
    this.name = EXTENSION_NAME;
    this.parser = parser;
    this.mode = mode;
    this.decode = decode;
    this._streams = new Map(); // bufferView index -> Promise of {decoded | player, info}
  }

  loadMesh(meshIndex) {
    const parser = this.parser;
    const meshDef = parser.json.meshes[meshIndex];
    const extensions = meshDef.primitives.map((primitive) => primitive.extensions?.[EXTENSION_NAME]);
    if (!extensions.some(Boolean)) return null;
    const streams = extensions.map((extension) => (extension ? this._stream(extension.bufferView) : null));
    return Promise.all([parser.loadMesh(meshIndex), ...streams]).then(([object, ...decoded]) => {
      const meshes = object.isGroup ? object.children : [object];
      meshes.forEach((mesh, i) => {
        if (decoded[i]) this._fill(mesh, meshDef.primitives[i], extensions[i], decoded[i]);
      });
      return object;
    });
  }

  afterRoot(gltf) {
    return Promise.all(this._streams.values()).then((streams) => {
      gltf.userData.msqStreams = streams.map(({ info }) => info);
      if (this.mode === "stream") gltf.userData.msqPlayers = streams.map(({ player }) => player);
    });
  }

  _stream(bufferView) {
    if (!this._streams.has(bufferView)) {
      const bytes = this.parser.getDependency("bufferView", bufferView).then((buffer) => new Uint8Array(buffer));
      this._streams.set(bufferView, bytes.then(async (data) => {
        const info = { bufferView, byteLength: data.byteLength };
        if (this.mode === "stream") {
          const player = new MSQPlayer(openStream(data));
          Object.assign(info, { vertexCount: player.vertexCount, frameCount: player.frameCount });
          return { player, meta: player.stream.meta, faces: player.stream.faces, info };
        }
        const decoded = await this.decode(data);
        Object.assign(info, { vertexCount: decoded.header.vertexCount, frameCount: decoded.header.frameCount });
        return { decoded, meta: decoded.meta, faces: decoded.faces, info };
      }));
    }
    return this._streams.get(bufferView);
  }

  _fill(mesh, primitive, extension, stream) {
    const part = submeshRange(stream, extension.submesh);
    const geometry = mesh.geometry;
    if (primitive.indices !== undefined) {
      const faces = stream.faces.subarray(3 * part.faceStart, 3 * (part.faceStart + part.faceCount));
      const indices = new Uint32Array(faces.length);
      for (let i = 0; i < faces.length; i++) indices[i] = faces[i] - part.vertexStart;
      geometry.setIndex(new BufferAttribute(indices, 1));
    }
    if (stream.player) {
      stream.player.attach(geometry, { firstVertex: part.vertexStart, vertexCount: part.vertexCount });
      delete geometry.morphAttributes.position;
      geometry.morphTargetsRelative = false;
      mesh.morphTargetInfluences = undefined;
      mesh.morphTargetDictionary = undefined;
      return;
    }
    const { positions, header } = stream.decoded;
    const frame = (t) => positions.subarray(3 * (t * header.vertexCount + part.vertexStart), 3 * (t * header.vertexCount + part.vertexStart + part.vertexCount));
    geometry.setAttribute("position", new BufferAttribute(frame(0), 3));
    const targets = [];
    for (let t = 1; t < header.frameCount; t++) targets.push(new BufferAttribute(frame(t), 3));
    geometry.morphAttributes.position = targets;
    geometry.morphTargetsRelative = false;
    geometry.computeBoundingBox();
    geometry.computeBoundingSphere();
    const weights = mesh.morphTargetInfluences?.slice();
    mesh.updateMorphTargets();
    if (weights?.length === targets.length) mesh.morphTargetInfluences.splice(0, weights.length, ...weights);
  }
}

/** Vertex and face range of sub-mesh `index` (the whole stream when it has no table). */
function submeshRange(stream, index) {
  const table = stream.meta?.submeshes;
  if (!table || table.length === 0) {
    if (index !== 0) throw new Error(`${EXTENSION_NAME}: submesh ${index} of a stream without a sub-mesh table`);
    return { vertexStart: 0, vertexCount: stream.info.vertexCount, faceStart: 0, faceCount: stream.faces.length / 3 };
  }
  const entry = table[index];
  if (!entry) throw new Error(`${EXTENSION_NAME}: submesh ${index} is not in the stream's table of ${table.length}`);
  return { vertexStart: entry.vertex_start, vertexCount: entry.vertex_count, faceStart: entry.face_start, faceCount: entry.face_count };
}
