// @meshseq/gltf-transform: a DECODE-ONLY glTF-Transform extension for
// MSQ_mesh_sequence_compression.
//
// Registered on an IO (`new NodeIO().registerExtensions([MSQMeshSequenceCompression])`),
// it decodes every meshseq stream of a document while it is read and fills the
// primitives it covers with plain glTF data: POSITION (frame 0), one relative morph
// target per later frame (frame t minus frame 0, in float32, as the extension's spec
// lays them out) and the indices.  The extension then removes itself from the
// document, so any later write produces a plain morph-target glTF.  Writing the
// extension (compressing) is not supported: encode with `meshseq encode`.
import { Accessor, Extension, GLB_BUFFER, PropertyType } from "@gltf-transform/core";
import { decode } from "@meshseq/decoder";

export const EXTENSION_NAME = "MSQ_mesh_sequence_compression";

export class MSQMeshSequenceCompression extends Extension {
  static EXTENSION_NAME = EXTENSION_NAME;
  extensionName = EXTENSION_NAME;
  prereadTypes = [PropertyType.PRIMITIVE];

  /** Fill the covered accessors from the decoded streams, before primitives are read. */
  preread(context) {
    const json = context.jsonDoc.json;
    const decoded = new Map(); // bufferView -> decode() result
    for (const [meshIndex, meshDef] of (json.meshes ?? []).entries()) {
      for (const [primitiveIndex, primitiveDef] of meshDef.primitives.entries()) {
        const extension = primitiveDef.extensions?.[EXTENSION_NAME];
        if (!extension) continue;
        const where = `mesh ${meshIndex} primitive ${primitiveIndex}`;
        if (!decoded.has(extension.bufferView)) decoded.set(extension.bufferView, decode(streamBytes(context, extension.bufferView)));
        fillPrimitive(context, primitiveDef, decoded.get(extension.bufferView), extension.submesh, where);
      }
    }
    return this;
  }

  read() {
    // The covered data is plain glTF now: nothing of the extension is left to write.
    for (const mesh of this.document.getRoot().listMeshes()) {
      for (const primitive of mesh.listPrimitives()) primitive.setExtension(EXTENSION_NAME, null);
    }
    this.dispose();
    return this;
  }

  write() {
    return this;
  }
}

function streamBytes(context, bufferView) {
  const json = context.jsonDoc.json;
  const view = json.bufferViews?.[bufferView];
  if (!view) throw new Error(`${EXTENSION_NAME}: bufferView ${bufferView} does not exist`);
  const buffer = json.buffers[view.buffer];
  const resource = buffer.uri ? context.jsonDoc.resources[buffer.uri] : context.jsonDoc.resources[GLB_BUFFER];
  return resource.subarray(view.byteOffset ?? 0, (view.byteOffset ?? 0) + view.byteLength);
}

/** Set the arrays of the primitive's POSITION, target and index accessors (spec: Decoding). */
function fillPrimitive(context, primitiveDef, stream, submesh, where) {
  const { header, positions, faces } = stream;
  const part = submeshRange(stream, submesh, where);
  const frame = (t) => positions.subarray(3 * (t * header.vertexCount + part.vertexStart),
    3 * (t * header.vertexCount + part.vertexStart + part.vertexCount));
  const accessor = (index, what, itemSize, count) => {
    const result = context.accessors[index];
    if (!result || result.getElementSize() !== itemSize || result.getCount() !== count) {
      throw new Error(`${EXTENSION_NAME}: ${where}: ${what} accessor ${index} does not fit the stream (count ${count})`);
    }
    return result;
  };
  const base = frame(0);
  accessor(primitiveDef.attributes.POSITION, "POSITION", 3, part.vertexCount).setArray(base.slice());
  const targets = primitiveDef.targets ?? [];
  if (targets.length !== header.frameCount - 1) {
    throw new Error(`${EXTENSION_NAME}: ${where}: ${targets.length} morph targets for ${header.frameCount} frames`);
  }
  targets.forEach((target, j) => {
    const current = frame(j + 1);
    const delta = new Float32Array(current.length);
    for (let i = 0; i < delta.length; i++) delta[i] = current[i] - base[i]; // float32 difference, rounded once
    accessor(target.POSITION, `target ${j} POSITION`, 3, part.vertexCount).setArray(delta);
  });
  if (primitiveDef.indices !== undefined) {
    const triangles = faces.subarray(3 * part.faceStart, 3 * (part.faceStart + part.faceCount));
    const indices = accessor(primitiveDef.indices, "indices", 1, triangles.length);
    const ArrayType = { [Accessor.ComponentType.UNSIGNED_BYTE]: Uint8Array, [Accessor.ComponentType.UNSIGNED_SHORT]: Uint16Array }[indices.getComponentType()] ?? Uint32Array;
    indices.setArray(ArrayType.from(triangles, (index) => index - part.vertexStart));
  }
}

function submeshRange(stream, index, where) {
  const table = stream.meta?.submeshes ?? [];
  if (table.length === 0) {
    if (index !== 0) throw new Error(`${EXTENSION_NAME}: ${where}: submesh ${index} of a stream without a sub-mesh table`);
    return { vertexStart: 0, vertexCount: stream.header.vertexCount, faceStart: 0, faceCount: stream.faces.length / 3 };
  }
  const entry = table[index];
  if (!entry) throw new Error(`${EXTENSION_NAME}: ${where}: submesh ${index} is not in the stream's table of ${table.length}`);
  return { vertexStart: entry.vertex_start, vertexCount: entry.vertex_count, faceStart: entry.face_start, faceCount: entry.face_count };
}
