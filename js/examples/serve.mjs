// A tiny static file server for the example page and the browser tests.
//
//   node js/examples/serve.mjs [--port N] [--data DIR]
//
// Serves the project root (two folders up from here) on 127.0.0.1 and, with --data,
// the files of DIR under /data/.  Prints its address ("http://127.0.0.1:PORT/") as the
// first line of stdout once listening (--port 0, the default, picks a free port).
// GET and HEAD only; a path that leaves its root (.., symlinks) is a 404.
import fs from "node:fs";
import http from "node:http";
import path from "node:path";
import { fileURLToPath } from "node:url";

const TYPES = {
  ".html": "text/html; charset=utf-8",
  ".js": "text/javascript; charset=utf-8",
  ".mjs": "text/javascript; charset=utf-8",
  ".json": "application/json",
  ".map": "application/json",
  ".wasm": "application/wasm",
  ".css": "text/css",
  ".png": "image/png",
  ".jpg": "image/jpeg",
  ".glb": "model/gltf-binary",
  ".gltf": "model/gltf+json",
};

function parseArguments(argv) {
  const options = { port: 0, data: null };
  for (let i = 0; i < argv.length; i++) {
    const value = argv[i + 1];
    if (argv[i] === "--port" && value !== undefined) options.port = Number(value);
    else if (argv[i] === "--data" && value !== undefined) options.data = fs.realpathSync(value);
    else throw new Error(`usage: serve.mjs [--port N] [--data DIR] (got ${argv[i]})`);
    i++;
  }
  return options;
}

/** Real path of `relative` inside `root`, or null when it is missing or escapes root. */
function resolveInside(root, relative) {
  let real;
  try {
    real = fs.realpathSync(path.join(root, relative));
  } catch {
    return null;
  }
  if (real !== root && !real.startsWith(root + path.sep)) return null;
  return fs.statSync(real).isFile() ? real : null;
}

const options = parseArguments(process.argv.slice(2));
const projectRoot = fs.realpathSync(path.join(path.dirname(fileURLToPath(import.meta.url)), "..", ".."));

const server = http.createServer((request, response) => {
  if (request.method !== "GET" && request.method !== "HEAD") {
    response.writeHead(405, { Allow: "GET, HEAD" }).end();
    return;
  }
  let urlPath;
  try {
    urlPath = decodeURIComponent(new URL(request.url, "http://localhost").pathname);
  } catch {
    response.writeHead(400).end();
    return;
  }
  const file = options.data && urlPath.startsWith("/data/")
    ? resolveInside(options.data, urlPath.slice("/data/".length))
    : resolveInside(projectRoot, urlPath.endsWith("/") ? urlPath + "index.html" : urlPath);
  if (file === null) {
    response.writeHead(404, { "Content-Type": "text/plain" }).end("not found\n");
    return;
  }
  const type = TYPES[path.extname(file).toLowerCase()] ?? "application/octet-stream";
  response.writeHead(200, { "Content-Type": type, "Content-Length": fs.statSync(file).size, "Cache-Control": "no-store" });
  if (request.method === "HEAD") response.end();
  else fs.createReadStream(file).pipe(response);
});

server.listen(options.port, "127.0.0.1", () => {
  process.stdout.write(`http://127.0.0.1:${server.address().port}/\n`);
});
