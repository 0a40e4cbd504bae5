// Read a .msq.glb with glTF-Transform and @meshseq/gltf-transform, write it back:
//   node tests/js/gltf_transform_plain.mjs IN.msq.glb OUT.glb
// (the extension decodes while reading, so OUT is plain morph-target glTF).
import { NodeIO } from "@gltf-transform/core";
import { MSQMeshSequenceCompression } from "@meshseq/gltf-transform";

const [input, output] = process.argv.slice(2);
const io = new NodeIO().registerExtensions([MSQMeshSequenceCompression]);
const document = await io.read(input);
await io.write(output, document);
