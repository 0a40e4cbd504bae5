// @meshseq/three: three.js support for meshseq streams and MSQ_mesh_sequence_compression.
export { MSQPlugin } from "./plugin.js";
export { MSQPlayer } from "./player.js";
export { workerDecoder } from "./worker.js";
export { EXTENSION_NAME } from "@meshseq/extension";
