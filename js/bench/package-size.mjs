// Shipped decoder sizes, minified and gzipped (level 9): @meshseq/decoder (its dist
// bundle minified by esbuild, as a web bundler would), @meshseq/three (with the decoder,
// without it, and its decode worker) and @meshseq/gltf-transform (with the decoder),
// bundled the same way with three.js and glTF-Transform left out (the page has them),
// meshoptimizer's decoder
// (meshopt_decoder.mjs, which embeds its wasm) and Draco's: the glTF-only wasm decoder
// three.js ships for GLTFLoader (libs/draco/gltf) and draco3d's full wasm decoder, each
// beside the JavaScript wrapper that loads it.  Prints one JSON object of byte counts.
//   node js/bench/package-size.mjs
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import zlib from "node:zlib";
import * as esbuild from "esbuild";

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "../..");
const pkg = (name, file) => path.join(root, "node_modules", name, file); // installed by npm ci
const gz = (bytes) => zlib.gzipSync(bytes, { level: 9 }).length;
const minified = async (file, external = []) =>
  Buffer.from((await esbuild.build({ entryPoints: [file], bundle: true, minify: true, format: "esm", write: false, external, logLevel: "error" })).outputFiles[0].contents);
const sizes = (bytes) => ({ minified: bytes.length, gzipped: gz(bytes) });
const page = ["three", "three/*", "@gltf-transform/core"];

const ours = await minified(path.join(root, "js/packages/decoder/dist/index.mjs"));
const three = path.join(root, "js/packages/three/src");
const web = {
  meshseq_three: sizes(await minified(path.join(three, "index.js"), page)),
  meshseq_three_without_decoder: sizes(await minified(path.join(three, "index.js"), [...page, "@meshseq/decoder"])),
  meshseq_three_decode_worker: sizes(await minified(path.join(three, "decode-worker.js"))),
  meshseq_gltf_transform: sizes(await minified(path.join(root, "js/packages/gltf-transform/src/index.js"), page)),
};
const meshopt = await minified(pkg("meshoptimizer", "meshopt_decoder.mjs"));
const threeDraco = (file) => fs.readFileSync(pkg("three", `examples/jsm/libs/draco/gltf/${file}`));
const dracoGltfWasm = threeDraco("draco_decoder.wasm"), dracoGltfJs = threeDraco("draco_wasm_wrapper.js");
const dracoWasm = fs.readFileSync(pkg("draco3d", "draco_decoder.wasm"));
const dracoJs = fs.readFileSync(pkg("draco3d", "draco_decoder_nodejs.js"));
console.log(JSON.stringify({
  meshseq_decoder: sizes(ours),
  ...web,
  meshopt_decoder: sizes(meshopt),
  draco_gltf_decoder_wasm: { bytes: dracoGltfWasm.length, gzipped: gz(dracoGltfWasm) },
  draco_gltf_wasm_wrapper_js: { bytes: dracoGltfJs.length, gzipped: gz(dracoGltfJs) },
  draco_decoder_wasm: { bytes: dracoWasm.length, gzipped: gz(dracoWasm) },
  draco_decoder_js: { bytes: dracoJs.length, gzipped: gz(dracoJs) },
}, null, 1));
