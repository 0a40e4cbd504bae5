// The meshseq example viewer: drop or pick a .msq.glb (played through the GLTFLoader
// plugin as morph targets, or through the streaming player) or a raw .msq stream
// (streaming player).  `window.viewer` exposes the same operations to scripts (the
// browser tests drive it): open(source, {mode}), seek(seconds), play(), pause(),
// render(), and the current scene, camera and statistics.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { openStream } from "@meshseq/decoder";
import { MSQPlugin, MSQPlayer, EXTENSION_NAME, workerDecoder } from "@meshseq/three";

const element = (id) => document.getElementById(id);
const ui = {
  view: element("view"), file: element("file"), mode: element("mode"), clip: element("clip"),
  play: element("play"), timeline: element("timeline"), clock: element("clock"),
  stats: element("stats"), error: element("error"),
};

const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
renderer.setClearColor(0x1d1f24);
ui.view.appendChild(renderer.domElement);
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
const controls = new OrbitControls(camera, renderer.domElement);
const clock = new THREE.Clock();

/** What is loaded: the scene root, and one playback (mixer action or stream players). */
let content = null;

function lights() {
  const group = new THREE.Group();
  group.add(new THREE.HemisphereLight(0xffffff, 0x404050, 2.0));
  const sun = new THREE.DirectionalLight(0xffffff, 1.5);
  sun.position.set(1, 2, 3);
  group.add(sun);
  return group;
}

function resize() {
  const { clientWidth: width, clientHeight: height } = ui.view;
  renderer.setSize(width, height, false);
  camera.aspect = width / Math.max(height, 1);
  camera.updateProjectionMatrix();
}

/** Point the camera at the object's bounding box (taken once, at the shown frame). */
function frameCamera(object) {
  object.updateMatrixWorld(true);
  const box = new THREE.Box3().setFromObject(object, true);
  const size = box.getSize(new THREE.Vector3()).length() || 1;
  const center = box.getCenter(new THREE.Vector3());
  const distance = size / (2 * Math.tan(THREE.MathUtils.degToRad(camera.fov) / 2));
  camera.position.copy(center).add(new THREE.Vector3(0, size * 0.1, distance));
  camera.near = distance / 100;
  camera.far = distance * 100;
  camera.updateProjectionMatrix();
  controls.target.copy(center);
  controls.update();
}

async function readSource(source) {
  if (source instanceof ArrayBuffer) return { bytes: new Uint8Array(source), name: "buffer" };
  if (typeof source === "string") {
    const response = await fetch(source);
    if (!response.ok) throw new Error(`${source}: HTTP ${response.status}`);
    return { bytes: new Uint8Array(await response.arrayBuffer()), name: source.split("/").pop() };
  }
  return { bytes: new Uint8Array(await source.arrayBuffer()), name: source.name };
}

const isGlb = (bytes) => bytes.length >= 4 && new TextDecoder().decode(bytes.subarray(0, 4)) === "glTF";

/** Decoding off the main thread, for the "morph-worker" mode (created on first use). */
let inWorker = null;

async function loadGltf(bytes, mode) {
  if (mode === "morph-worker") inWorker ??= workerDecoder({ decoderURL: import.meta.resolve("@meshseq/decoder") });
  const options = mode === "morph-worker" ? { mode: "morph", decode: inWorker } : { mode };
  const loader = new GLTFLoader().register((parser) => new MSQPlugin(parser, options));
  const buffer = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
  return new Promise((resolve, reject) => loader.parse(buffer, "", resolve, reject));
}

/**
 * Open a .msq.glb or .msq (URL, File or ArrayBuffer) in "morph", "morph-worker" or
 * "stream" mode.  A file that does not load is refused with its error on the page (the
 * decoder's errors carry a `kind`: not-a-stream, unsupported, corrupt, limit).
 */
async function open(source, options) {
  ui.error.textContent = "";
  try {
    return await load(source, options);
  } catch (error) {
    showError(error);
    throw error;
  }
}

async function load(source, { mode = ui.mode.value } = {}) {
  const { bytes, name } = await readSource(source);
  const root = new THREE.Group();
  root.add(lights());
  let playback;
  let streamBytes = 0;
  let vertices = 0;
  let frames = 0;
  if (isGlb(bytes)) {
    const gltf = await loadGltf(bytes, mode);
    root.add(gltf.scene);
    const players = gltf.userData.msqPlayers ?? [];
    for (const info of gltf.userData.msqStreams ?? []) {
      streamBytes += info.byteLength;
      vertices += info.vertexCount;
      frames = Math.max(frames, info.frameCount);
    }
    playback = mode === "stream" && players.length
      ? streamPlayback(players, gltf)
      : mixerPlayback(gltf);
  } else {
    const stream = openStream(bytes);
    const player = new MSQPlayer(stream);
    root.add(player.createMesh());
    streamBytes = bytes.length;
    vertices = stream.vertexCount;
    frames = stream.frameCount;
    playback = streamPlayback([player], null);
    mode = "stream";
  }
  if (content) dispose(content.root);
  content = { root, playback, name, mode, bytes: bytes.length, streamBytes, vertices, frames };
  if (isGlb(bytes)) ui.mode.value = mode;
  frameCamera(root);
  fillClips(playback.clips);
  ui.play.disabled = ui.timeline.disabled = false;
  ui.timeline.max = String(playback.duration);
  seek(playback.start);
  return state();
}

/**
 * One clip at a time on a mixer, sampled at the times the viewer asks for: the viewer
 * wraps playback itself, so the clip is played once and clamped (its last key shows at
 * its own time instead of wrapping to the first).
 */
function clipTimeline(root) {
  const mixer = new THREE.AnimationMixer(root);
  let action = null;
  return {
    select(clip) {
      mixer.stopAllAction();
      action = clip ? mixer.clipAction(clip) : null;
      if (action) {
        action.setLoop(THREE.LoopOnce, 1);
        action.clampWhenFinished = true;
      }
    },
    seek(seconds) {
      if (!action) return;
      action.reset().play();
      mixer.setTime(seconds);
    },
  };
}

/** Free the GPU memory of what was shown before. */
function dispose(root) {
  root.traverse((object) => {
    object.geometry?.dispose();
    for (const material of [object.material ?? []].flat()) {
      for (const value of Object.values(material)) if (value?.isTexture) value.dispose();
      material.dispose();
    }
  });
}

/** Playback through AnimationMixer (the plugin's morph targets, or any glTF animation). */
function mixerPlayback(gltf) {
  const timeline = clipTimeline(gltf.scene);
  const clips = gltf.animations;
  const playback = {
    clips: clips.map((clip) => clip.name),
    start: 0,
    duration: 0,
    time: 0,
    playing: false,
    select(index) {
      timeline.select(clips[index]);
      playback.duration = clips[index]?.duration ?? 0;
    },
    seek(seconds) {
      playback.time = seconds;
      timeline.seek(seconds);
    },
    advance(delta) {
      if (playback.playing && playback.duration > 0) playback.seek((playback.time + delta) % playback.duration);
    },
  };
  playback.select(0);
  return playback;
}

/**
 * Playback through MSQPlayer instances (streaming; one position buffer per stream).  The
 * players' ranges are the clips; a range that belongs to a glTF animation also plays
 * that animation's node channels through a mixer, at the same time.
 */
function streamPlayback(players, gltf) {
  const [lead] = players;
  const timeline = gltf ? clipTimeline(gltf.scene) : null;
  const playback = {
    clips: lead.ranges.map((range) => range.clipName),
    start: 0,
    duration: 0,
    time: 0,
    playing: false,
    select(index) {
      for (const player of players) player.select(index);
      playback.start = lead.start;
      playback.duration = lead.duration;
      timeline?.select(gltf.animations[lead.range.animation]);
    },
    seek(seconds) {
      playback.time = seconds;
      for (const player of players) player.seek(seconds);
      timeline?.seek(seconds);
    },
    advance(delta) {
      if (!playback.playing) return;
      const offset = playback.duration > 0 ? (playback.time - playback.start + delta) % playback.duration : 0;
      playback.seek(playback.start + offset);
    },
    players,
  };
  playback.select(0);
  return playback;
}

/** Select the clip (animation, or range of a stream) called `name`; returns its index. */
function selectClip(name) {
  const index = content.playback.clips.indexOf(name);
  if (index < 0) throw new Error(`no clip named ${JSON.stringify(name)} (clips: ${content.playback.clips.join(", ")})`);
  ui.clip.value = String(index);
  content.playback.select(index);
  seek(content.playback.start);
  return index;
}

function fillClips(names) {
  ui.clip.replaceChildren(...names.map((name, index) => new Option(name, String(index))));
  ui.clip.disabled = names.length < 2;
}

function seek(seconds) {
  if (!content) return;
  content.playback.seek(seconds);
  render();
}

function render() {
  if (content) {
    const { time, start, duration } = content.playback;
    ui.timeline.min = String(start);
    ui.timeline.max = String(start + duration);
    ui.timeline.value = String(time);
    ui.clock.textContent = `${time.toFixed(3)} s / ${(start + duration).toFixed(3)} s`;
    ui.stats.textContent = statsLine(state());
    renderer.render(content.root, camera);
  }
}

function state() {
  if (!content) return null;
  const { name, mode, bytes, streamBytes, vertices, frames, playback } = content;
  const bpvf = vertices && frames ? (8 * streamBytes) / (vertices * frames) : 0;
  const frame = playback.players ? playback.players[0].frame : null;
  return { name, mode, bytes, streamBytes, vertices, frames, bpvf, time: playback.time, frame, playing: playback.playing };
}

function statsLine({ name, bytes, streamBytes, vertices, frames, bpvf, frame }) {
  const kb = (n) => `${(n / 1024).toFixed(1)} KiB`;
  const shown = frame === null ? "" : `   frame ${frame}`;
  return `${name}: ${frames} frames x ${vertices} vertices   file ${kb(bytes)}   stream ${kb(streamBytes)}   ${bpvf.toFixed(2)} bpvf${shown}`;
}

function play() {
  content.playback.playing = true;
  ui.play.textContent = "pause";
}

function pause() {
  content.playback.playing = false;
  ui.play.textContent = "play";
}

function showError(error) {
  ui.error.textContent = `${error.kind ? `${error.kind}: ` : ""}${error.message ?? error}`;
}

const ignore = () => {}; // open() has shown the error
ui.file.addEventListener("change", () => ui.file.files[0] && open(ui.file.files[0]).catch(ignore));
ui.play.addEventListener("click", () => (content.playback.playing ? pause() : play()));
ui.timeline.addEventListener("input", () => seek(Number(ui.timeline.value)));
ui.clip.addEventListener("change", () => {
  content.playback.select(Number(ui.clip.value));
  seek(content.playback.start);
});
ui.mode.addEventListener("change", () => ui.file.files[0] && open(ui.file.files[0]).catch(ignore));
window.addEventListener("dragover", (event) => {
  event.preventDefault();
  document.body.classList.add("dragging");
});
window.addEventListener("dragleave", () => document.body.classList.remove("dragging"));
window.addEventListener("drop", (event) => {
  event.preventDefault();
  document.body.classList.remove("dragging");
  const file = event.dataTransfer.files[0];
  if (file) open(file).catch(ignore);
});
window.addEventListener("resize", resize);
controls.addEventListener("change", render);
resize();

renderer.setAnimationLoop(() => {
  const delta = clock.getDelta();
  if (content?.playback.playing) {
    content.playback.advance(delta);
    render();
  }
});

window.viewer = {
  THREE, EXTENSION_NAME, open, selectClip, seek, play, pause, render, state,
  get scene() { return content?.root ?? null; },
  get camera() { return camera; },
  get playback() { return content?.playback ?? null; },
};
document.body.dataset.ready = "true";
