// Independent playback with three.js: read a JSON request from stdin,
//   [{"file": path, "times": [t0, t1, ...], "animation": name or index (optional)}, ...],
// load each file with GLTFLoader.parse (textures skipped: Node has no image decoder;
// ProgressEvent shimmed),
// play the named animation (default the first) and, at each time, print every mesh's vertex positions in
// world space (Mesh.getVertexPosition applies morph targets and skinning, then
// matrixWorld).  Output (stdout), meshes in scene traversal order:
//   [{"file", "meshes": [{"name", "count", "positions": [[x0, y0, z0, x1, ...] per time]}]}]
import fs from "node:fs";
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";

// FileLoader (data-URI buffers) reports progress with the browser's ProgressEvent.
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) { super(type); Object.assign(this, init); }
};
const skipTextures = () => ({ name: "meshseq_skip_textures", loadTexture: () => Promise.resolve(null) });

function parse(file) {
  const bytes = fs.readFileSync(file);
  const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  const loader = new GLTFLoader().register(skipTextures);
  return new Promise((resolve, reject) => loader.parse(data, "", resolve, reject));
}

const requests = JSON.parse(fs.readFileSync(0, "utf8"));
const results = [];
for (const { file, times, animation = 0 } of requests) {
  const gltf = await parse(file);
  const scene = gltf.scene;
  const meshes = [];
  scene.traverse((object) => { if (object.isMesh) meshes.push(object); });
  const mixer = new THREE.AnimationMixer(scene);
  const clip = typeof animation === "string" ? gltf.animations.find((c) => c.name === animation)
    : gltf.animations[animation];
  if (gltf.animations.length && !clip) throw new Error(`${file}: no animation ${animation}`);
  const action = clip ? mixer.clipAction(clip) : null;
  if (action) {
    action.setLoop(THREE.LoopOnce, 1);
    action.clampWhenFinished = true;
  }
  const out = meshes.map((mesh) => ({ name: mesh.name, count: mesh.geometry.attributes.position.count, positions: [] }));
  const vertex = new THREE.Vector3();
  for (const t of times) {
    if (action) {
      action.reset().play();
      mixer.setTime(t);
    }
    scene.updateMatrixWorld(true);
    meshes.forEach((mesh, m) => {
      const flat = new Array(3 * out[m].count);
      for (let i = 0; i < out[m].count; i++) {
        mesh.getVertexPosition(i, vertex).applyMatrix4(mesh.matrixWorld);
        flat[3 * i] = vertex.x;
        flat[3 * i + 1] = vertex.y;
        flat[3 * i + 2] = vertex.z;
      }
      out[m].positions.push(flat);
    });
  }
  results.push({ file, meshes: out });
}
process.stdout.write(JSON.stringify(results));
