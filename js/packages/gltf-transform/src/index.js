// @meshseq/gltf-transform: a DECODE-ONLY glTF-Transform extension for
// MSQ_mesh_sequence_compression (extension JSON revision 2).
//
// Registered on an IO (`new NodeIO().registerExtensions([MSQMeshSequenceCompression])`),
// it decodes every sequence of a document while the document is read and turns it into
// plain glTF, as the extension's spec defines it (Decoding; Restoring plain glTF): every
// covered primitive gets its POSITION (frame 0), indices, NORMAL (when declared) and one
// relative morph target per frame of the stream; every range gets its weights channels,
// in its animation or in a new animation named after the range.  The extension then
// removes itself from the document, so a later write produces a plain morph-target
// glTF.  Writing the extension (compressing) is not supported: encode with
// `meshseq encode`.
import { Accessor, Extension, GLB_BUFFER } from "@gltf-transform/core";
import { decode } from "@meshseq/decoder";
import { EXTENSION_NAME, partFrame, sequenceRanges, submeshRange, vertexNormals } from "@meshseq/extension";

export { EXTENSION_NAME };

export class MSQMeshSequenceCompression extends Extension {
  static EXTENSION_NAME = EXTENSION_NAME;
  extensionName = EXTENSION_NAME;

  read(context) {
    const json = context.jsonDoc.json;
    const sequences = json.extensions?.[EXTENSION_NAME]?.sequences ?? [];
    const covered = coveredMeshes(json, sequences.length);
    sequences.forEach((definition, s) => {
      const stream = decode(streamBytes(context, definition.bufferView, s));
      const ranges = sequenceRanges(definition, stream.times, json.animations);
      const meshes = [...covered].filter(([, sequence]) => sequence === s).map(([mesh]) => mesh);
      for (const meshIndex of meshes) this._fillMesh(context, meshIndex, stream);
      const nodes = (json.nodes ?? []).flatMap((node, n) => (meshes.includes(node.mesh) ? [context.nodes[n]] : []));
      for (const range of ranges) this._addChannels(context, range, nodes, stream.header.frameCount, definition.interpolation ?? "LINEAR");
    });
    for (const mesh of this.document.getRoot().listMeshes()) {
      for (const primitive of mesh.listPrimitives()) primitive.setExtension(EXTENSION_NAME, null);
    }
    this.dispose(); // nothing of the extension is left to write
    return this;
  }

  write() {
    return this;
  }

  _buffer() {
    return this.document.getRoot().listBuffers()[0] ?? this.document.createBuffer();
  }

  _createAccessor(array, type) {
    return this.document.createAccessor().setType(type).setArray(array).setBuffer(this._buffer());
  }

  /** POSITION, indices, NORMAL and the T relative targets of every primitive of a mesh. */
  _fillMesh(context, meshIndex, stream) {
    const meshDef = context.jsonDoc.json.meshes[meshIndex];
    const mesh = context.meshes[meshIndex];
    const { header, positions, faces } = stream;
    meshDef.primitives.forEach((primitiveDef, p) => {
      const where = `mesh ${meshIndex} primitive ${p}`;
      const primitive = mesh.listPrimitives()[p];
      const part = submeshRange({ meta: stream.meta, vertexCount: header.vertexCount, faceCount: faces.length / 3 }, primitiveDef.extensions[EXTENSION_NAME].submesh);
      const frame = (t) => partFrame(positions, header.vertexCount, part, t);
      const triangles = faces.subarray(3 * part.faceStart, 3 * (part.faceStart + part.faceCount));
      const local = Uint32Array.from(triangles, (index) => index - part.vertexStart);
      const fill = (semantic, accessorIndex, elementSize, array) => {
        const accessorDef = context.jsonDoc.json.accessors?.[accessorIndex];
        const count = array.length / elementSize;
        if (accessorDef?.count !== count || accessorDef.type !== (elementSize === 3 ? "VEC3" : "SCALAR")) {
          throw new Error(`${EXTENSION_NAME}: ${where}: the ${semantic} accessor does not fit the stream (${count} elements)`);
        }
        context.accessors[accessorIndex].setArray(array).setBuffer(this._buffer());
      };
      fill("POSITION", primitiveDef.attributes.POSITION, 3, frame(0).slice());
      if (primitiveDef.indices !== undefined) {
        const componentType = context.jsonDoc.json.accessors[primitiveDef.indices]?.componentType;
        const ArrayType = { [Accessor.ComponentType.UNSIGNED_BYTE]: Uint8Array, [Accessor.ComponentType.UNSIGNED_SHORT]: Uint16Array }[componentType] ?? Uint32Array;
        fill("indices", primitiveDef.indices, 1, ArrayType.from(local));
      }
      const hasNormals = primitiveDef.attributes.NORMAL !== undefined;
      const normal0 = hasNormals ? vertexNormals(frame(0), local) : null;
      if (hasNormals) fill("NORMAL", primitiveDef.attributes.NORMAL, 3, normal0);
      for (const target of primitive.listTargets()) primitive.removeTarget(target);
      for (let t = 0; t < header.frameCount; t++) {
        const target = this.document.createPrimitiveTarget(String(t));
        target.setAttribute("POSITION", this._createAccessor(difference(frame(t), frame(0)), Accessor.Type.VEC3));
        if (hasNormals) target.setAttribute("NORMAL", this._createAccessor(difference(vertexNormals(frame(t), local), normal0), Accessor.Type.VEC3));
        primitive.addTarget(target);
      }
    });
    mesh.setWeights(new Array(header.frameCount).fill(0));
  }

  /** The range's weights channels (spec, Decoding: Animations) on every covered node. */
  _addChannels(context, range, nodes, targetCount, interpolation) {
    const animation = range.animation !== null ? context.animations[range.animation] : this.document.createAnimation(range.name);
    const weights = new Float32Array(range.trackTimes.length * targetCount);
    range.trackFrames.forEach((frame, k) => { weights[k * targetCount + frame] = 1; });
    const sampler = this.document.createAnimationSampler()
      .setInput(this._createAccessor(range.trackTimes, Accessor.Type.SCALAR))
      .setOutput(this._createAccessor(weights, Accessor.Type.SCALAR))
      .setInterpolation(interpolation);
    animation.addSampler(sampler);
    for (const node of nodes) {
      animation.addChannel(this.document.createAnimationChannel().setSampler(sampler).setTargetNode(node).setTargetPath("weights"));
    }
  }
}

/** Mesh index -> sequence index of every mesh with a covered primitive (one sequence per mesh). */
function coveredMeshes(json, sequenceCount) {
  const covered = new Map();
  (json.meshes ?? []).forEach((meshDef, m) => {
    const uses = meshDef.primitives.map((primitive) => primitive.extensions?.[EXTENSION_NAME]);
    if (!uses.some(Boolean)) return;
    const sequence = uses[0]?.sequence;
    if (!uses.every((use) => use?.sequence === sequence) || !(sequence >= 0 && sequence < sequenceCount)) {
      throw new Error(`${EXTENSION_NAME}: mesh ${m}: every primitive must name the same existing sequence`);
    }
    covered.set(m, sequence);
  });
  return covered;
}

function streamBytes(context, bufferView, sequence) {
  const json = context.jsonDoc.json;
  const view = json.bufferViews?.[bufferView];
  if (!view) throw new Error(`${EXTENSION_NAME}: sequence ${sequence}: bufferView ${bufferView} does not exist`);
  const buffer = json.buffers[view.buffer];
  const resource = buffer.uri ? context.jsonDoc.resources[buffer.uri] : context.jsonDoc.resources[GLB_BUFFER];
  return resource.subarray(view.byteOffset ?? 0, (view.byteOffset ?? 0) + view.byteLength);
}

/** a - b per component, in float32 (each difference rounded once). */
function difference(a, b) {
  const out = new Float32Array(a.length);
  for (let i = 0; i < a.length; i++) out[i] = a[i] - b[i];
  return out;
}
