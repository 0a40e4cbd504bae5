// GLTFLoader plugin for MSQ_mesh_sequence_compression (extension JSON revision 2).
//
// three.js 0.187 has no per-accessor hook, so the plugin wraps `loadMesh`: for a mesh
// whose primitives carry the extension it lets the parser build the mesh as usual
// (materials, texture coordinates, names, extras; the covered accessors, which have no
// bufferView, come out as zeros), decodes the sequence's stream (once per file, shared
// by every primitive of the sequence) and fills the geometry from it.  `afterRoot` adds
// the animations' weights tracks, which the file does not store.
//
// mode "morph" (default): POSITION = frame 0, the indices, and one morph target per
//   frame of the stream, so the animations play through AnimationMixer like any morph
//   animation.  The targets are stored ABSOLUTE (target j = frame j, with
//   geometry.morphTargetsRelative = false: three.js blends (1 - sum w) base + sum w target):
//   the same animation as the spec's relative targets, but a one-hot weight shows frame j
//   bit-exactly instead of frame 0 + (frame j - frame 0) rounded twice.  Normals (for a
//   primitive that declares NORMAL) are computed per frame into absolute normal targets.
// mode "stream": no morph targets; every covered geometry's position is a view of an
//   MSQPlayer's one frame buffer (gltf.userData.msqPlayers, one per sequence), and the
//   animations keep only their node channels.
import { AnimationClip, BufferAttribute, InterpolateDiscrete, InterpolateLinear, NumberKeyframeTrack } from "three";
import { decode, openStream } from "@meshseq/decoder";
import { MSQPlayer } from "./player.js";
import { EXTENSION_NAME, partFrame, sequenceRanges, submeshRange, vertexNormals } from "@meshseq/extension";

/** Decode in this thread (the default `decode` option). */
const decodeHere = async (bytes) => decode(bytes);

export class MSQPlugin {
  /**
   * @param {import("three/addons/loaders/GLTFLoader.js").GLTFParser} parser
   * @param {{mode?: "morph" | "stream", decode?: (bytes: Uint8Array) => Promise<object>}} [options]
   *   `decode` replaces the in-thread decoder in morph mode, e.g. with `workerDecoder()`.
   */
  constructor(parser, { mode = "morph", decode = decodeHere } = {}) {
    if (mode !== "morph" && mode !== "stream") throw new Error(`MSQPlugin: unknown mode ${mode}`);
    this.name = EXTENSION_NAME;
    this.parser = parser;
    this.mode = mode;
    this.decode = decode;
    this._sequences = new Map(); // sequence index -> Promise of the decoded sequence
    this._coveredMeshes = new Map(); // mesh index -> sequence index
  }

  loadMesh(meshIndex) {
    const parser = this.parser;
    const meshDef = parser.json.meshes[meshIndex];
    const extensions = meshDef.primitives.map((primitive) => primitive.extensions?.[EXTENSION_NAME]);
    if (!extensions.some(Boolean)) return null;
    const sequenceIndex = extensions[0]?.sequence;
    if (!extensions.every((extension) => extension?.sequence === sequenceIndex)) {
      return Promise.reject(new Error(`${EXTENSION_NAME}: mesh ${meshIndex}: every primitive must be covered by the same sequence`));
    }
    this._coveredMeshes.set(meshIndex, sequenceIndex);
    return Promise.all([parser.loadMesh(meshIndex), this._sequence(sequenceIndex)]).then(([object, sequence]) => {
      const meshes = object.isGroup ? object.children : [object];
      meshes.forEach((mesh, i) => this._fill(mesh, extensions[i].submesh, sequence));
      return object;
    });
  }

  afterRoot(gltf) {
    return Promise.all(this._sequences.values()).then((sequences) => {
      gltf.userData.msqStreams = sequences.map(({ info }) => info);
      if (this.mode === "stream") gltf.userData.msqPlayers = sequences.map(({ player }) => player);
      else sequences.forEach((sequence) => this._addTracks(gltf, sequence));
    });
  }

  _sequence(index) {
    if (!this._sequences.has(index)) {
      const definition = this.parser.json.extensions?.[EXTENSION_NAME]?.sequences?.[index];
      if (!definition) return Promise.reject(new Error(`${EXTENSION_NAME}: sequence ${index} is not in the document`));
      const bytes = this.parser.getDependency("bufferView", definition.bufferView).then((buffer) => new Uint8Array(buffer));
      this._sequences.set(index, bytes.then((data) => this._open(index, definition, data)));
    }
    return this._sequences.get(index);
  }

  async _open(index, definition, data) {
    const info = { sequence: index, bufferView: definition.bufferView, byteLength: data.byteLength };
    if (this.mode === "stream") {
      const stream = openStream(data);
      const player = new MSQPlayer(stream, { ranges: definition.ranges, animations: this.parser.json.animations });
      Object.assign(info, { vertexCount: stream.vertexCount, frameCount: stream.frameCount });
      return { index, definition, info, player, stream: { meta: stream.meta, faces: stream.faces, vertexCount: stream.vertexCount } };
    }
    const decoded = await this.decode(data);
    const { vertexCount, frameCount } = decoded.header;
    Object.assign(info, { vertexCount, frameCount });
    const ranges = sequenceRanges(definition, decoded.times, this.parser.json.animations);
    return { index, definition, info, decoded, ranges, stream: { meta: decoded.meta, faces: decoded.faces, vertexCount } };
  }

  _fill(mesh, submesh, sequence) {
    const { stream } = sequence;
    const part = submeshRange({ ...stream, faceCount: stream.faces.length / 3 }, submesh);
    const geometry = mesh.geometry;
    if (geometry.index !== null || part.faceCount > 0) {
      const faces = stream.faces.subarray(3 * part.faceStart, 3 * (part.faceStart + part.faceCount));
      const indices = new Uint32Array(faces.length);
      for (let i = 0; i < faces.length; i++) indices[i] = faces[i] - part.vertexStart;
      geometry.setIndex(new BufferAttribute(indices, 1));
    }
    const withNormals = geometry.hasAttribute("normal") && geometry.index !== null;
    if (sequence.player) {
      sequence.player.attach(geometry, { firstVertex: part.vertexStart, vertexCount: part.vertexCount, normals: withNormals });
      return;
    }
    const { positions, header } = sequence.decoded;
    const frame = (t) => partFrame(positions, header.vertexCount, part, t);
    const targets = [];
    const normalTargets = [];
    for (let t = 0; t < header.frameCount; t++) {
      targets.push(new BufferAttribute(frame(t), 3));
      if (withNormals) normalTargets.push(new BufferAttribute(vertexNormals(frame(t), geometry.index.array), 3));
    }
    geometry.setAttribute("position", targets[0]);
    geometry.morphAttributes.position = targets;
    if (withNormals) {
      geometry.setAttribute("normal", normalTargets[0]);
      geometry.morphAttributes.normal = normalTargets;
    }
    geometry.morphTargetsRelative = false;
    geometry.computeBoundingBox();
    geometry.computeBoundingSphere();
    mesh.updateMorphTargets();
  }

  /** Per range, a weights track on every object showing a mesh of the sequence. */
  _addTracks(gltf, sequence) {
    const { parser } = this;
    const objects = [];
    gltf.scene.traverse((object) => {
      const association = parser.associations.get(object);
      if (object.morphTargetInfluences && association && this._coveredMeshes.get(association.meshes) === sequence.index) {
        objects.push(object);
      }
    });
    const targetCount = sequence.info.frameCount;
    const interpolation = (sequence.definition.interpolation ?? "LINEAR") === "STEP" ? InterpolateDiscrete : InterpolateLinear;
    for (const range of sequence.ranges) {
      const values = new Float32Array(range.trackTimes.length * targetCount);
      range.trackFrames.forEach((frame, k) => { values[k * targetCount + frame] = 1; });
      const tracks = objects.map((object) => new NumberKeyframeTrack(
        `${object.name || object.uuid}.morphTargetInfluences`, range.trackTimes, values, interpolation));
      if (range.animation !== null) {
        const clip = gltf.animations[range.animation];
        clip.tracks.push(...tracks);
        clip.resetDuration();
      } else {
        // named as GLTFLoader names the animation in the plain glTF, where it is appended
        gltf.animations.push(new AnimationClip(range.name || `animation_${gltf.animations.length}`, -1, tracks));
      }
    }
  }
}
