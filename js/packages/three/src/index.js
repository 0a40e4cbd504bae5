// @meshseq/three: three.js support for meshseq streams and MSQ_mesh_sequence_compression.
export { MSQPlugin, EXTENSION_NAME } from "./plugin.js";
export { MSQPlayer } from "./player.js";
export { workerDecoder } from "./worker.js";
