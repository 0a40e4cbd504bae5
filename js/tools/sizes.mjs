// Sizes of the project's JavaScript packages as a web page ships them: each entry point
// bundled by esbuild into one minified ES module (three.js and glTF-Transform left out,
// as the page already has them), then gzipped (level 9).  For scale, the same figures
// for meshoptimizer's decoder module (minified the same way) and Draco's decoder wasm,
// when those npm packages are installed.
//
//   node js/tools/sizes.mjs            prints a Markdown table
import fs from "node:fs";
import path from "node:path";
import { fileURLToPath } from "node:url";
import { gzipSync } from "node:zlib";
import * as esbuild from "esbuild";

const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..", "..");
const packages = path.join(root, "js", "packages");
const modules = path.join(root, "node_modules");
const external = ["three", "three/*", "@gltf-transform/core"];

async function minified(entry, externals = external) {
  const result = await esbuild.build({
    entryPoints: [entry], bundle: true, minify: true, format: "esm", target: "es2020",
    platform: "neutral", external: externals, write: false, legalComments: "none", logLevel: "error",
  });
  return Buffer.from(result.outputFiles[0].contents);
}

const rows = [
  ["@meshseq/decoder", "whole package", await minified(path.join(packages, "decoder", "dist", "index.mjs"))],
  ["@meshseq/three", "plugin + player + worker helper, decoder included", await minified(path.join(packages, "three", "src", "index.js"))],
  ["@meshseq/three", "without the decoder", await minified(path.join(packages, "three", "src", "index.js"), [...external, "@meshseq/decoder"])],
  ["@meshseq/three", "its decode worker (loads the decoder itself)", await minified(path.join(packages, "three", "src", "decode-worker.js"))],
  ["@meshseq/gltf-transform", "extension, decoder included", await minified(path.join(packages, "gltf-transform", "src", "index.js"))],
];
const meshopt = path.join(modules, "meshoptimizer", "meshopt_decoder.mjs");
if (fs.existsSync(meshopt)) rows.push(["meshoptimizer (reference)", "meshopt_decoder.mjs (wasm inside)", await minified(meshopt)]);
const draco = path.join(modules, "draco3d");
if (fs.existsSync(draco)) {
  const wasm = fs.readFileSync(path.join(draco, "draco_decoder.wasm"));
  rows.push(["draco3d (reference)", "draco_decoder.wasm", wasm]);
}

console.log("| package | what | minified bytes | gzipped bytes |");
console.log("|---|---|---:|---:|");
for (const [name, what, bytes] of rows) {
  console.log(`| ${name} | ${what} | ${bytes.length.toLocaleString("en")} | ${gzipSync(bytes, { level: 9 }).length.toLocaleString("en")} |`);
}
