// Builds dist/: src/ bundled by esbuild into one ES module (dist/index.mjs), and the
// type declarations by tsc.  dist/ is committed, so the decoder runs from a clean
// checkout (the conformance command, the example page) without a build step;
// `node build.mjs --check` (run by the tests) rebuilds into a temporary folder and
// fails if dist/ differs, so the committed file cannot drift from src/.
import { execFileSync } from "node:child_process";
import { createRequire } from "node:module";
import fs from "node:fs";
import os from "node:os";
import path from "node:path";
import { fileURLToPath } from "node:url";
import * as esbuild from "esbuild";

const here = path.dirname(fileURLToPath(import.meta.url));
const check = process.argv.includes("--check");
const outDir = check ? fs.mkdtempSync(path.join(os.tmpdir(), "meshseq-decoder-")) : path.join(here, "dist");

fs.rmSync(outDir, { recursive: true, force: true });
await esbuild.build({
  entryPoints: [path.join(here, "src/index.ts")],
  outfile: path.join(outDir, "index.mjs"),
  absWorkingDir: here,
  bundle: true,
  format: "esm",
  target: "es2020",
  platform: "neutral",
  legalComments: "none",
  logLevel: "error",
});
const tsc = path.join(path.dirname(createRequire(import.meta.url).resolve("typescript/package.json")), "bin", "tsc");
execFileSync(process.execPath, [tsc, "-p", path.join(here, "tsconfig.json"), "--outDir", outDir], { stdio: "inherit" });

if (check) {
  const committed = path.join(here, "dist");
  const names = (dir) => (fs.existsSync(dir) ? fs.readdirSync(dir).sort() : []);
  const stale = [...new Set([...names(outDir), ...names(committed)])].filter((name) => {
    const a = path.join(outDir, name), b = path.join(committed, name);
    return !fs.existsSync(a) || !fs.existsSync(b) || !fs.readFileSync(a).equals(fs.readFileSync(b));
  });
  fs.rmSync(outDir, { recursive: true, force: true });
  if (stale.length) {
    console.error(`dist/ is out of date with src/ (${stale.join(", ")}): run \`npm run build -w @meshseq/decoder\``);
    process.exit(1);
  }
}
