// Streaming playback of a meshseq stream: one position buffer, refilled frame by frame.
//
// Morph targets hold every frame on the GPU at once (three.js packs them into a float
// texture of V * (T - 1) * 16 bytes); this player holds ONE frame.  The decoder's
// `frame(t, out)` costs one frame when t follows the frame before; a seek decodes from
// the start of t's segment.  Either way the state is bounded by one key interval.
import { BufferAttribute, BufferGeometry, DynamicDrawUsage, Mesh, MeshStandardMaterial } from "three";

/**
 * Plays a `StreamDecoder` (from `@meshseq/decoder`'s `openStream`) into three.js
 * geometries.  Every attached geometry's `position` attribute is a view into the one
 * frame buffer, so decoding a frame updates all of them.
 */
export class MSQPlayer {
  /**
   * @param {import("@meshseq/decoder").StreamDecoder} stream
   * @param {{loop?: boolean}} [options]
   */
  constructor(stream, { loop = true } = {}) {
    this.stream = stream;
    this.loop = loop;
    this.times = Float64Array.from(stream.times);
    this.frameCount = this.times.length;
    this.vertexCount = stream.header.vertexCount;
    this.positions = new Float32Array(3 * this.vertexCount);
    this.playing = false;
    this.time = this.times[0];
    this.frame = -1;
    this._bindings = [];
    this._showFrame(0);
  }

  /** Seconds from the first frame's time to the last frame's. */
  get duration() {
    return this.times[this.frameCount - 1] - this.times[0];
  }

  /**
   * Show vertices `[firstVertex, firstVertex + vertexCount)` of the stream in `geometry`:
   * its position attribute becomes a view of the frame buffer; with `normals`, its
   * normals are recomputed for every frame shown.
   * @param {BufferGeometry} geometry
   * @param {{firstVertex?: number, vertexCount?: number, normals?: boolean}} [range]
   */
  attach(geometry, { firstVertex = 0, vertexCount = this.vertexCount - firstVertex, normals = geometry.hasAttribute("normal") } = {}) {
    const view = this.positions.subarray(3 * firstVertex, 3 * (firstVertex + vertexCount));
    const attribute = new BufferAttribute(view, 3);
    attribute.setUsage(DynamicDrawUsage);
    geometry.setAttribute("position", attribute);
    this._bindings.push({ geometry, normals });
    this._refresh({ geometry, normals });
    return geometry;
  }

  /** A Mesh of the whole stream (its faces, normals recomputed per frame). */
  createMesh(material = new MeshStandardMaterial({ color: 0xb0b8c8, flatShading: false })) {
    const geometry = new BufferGeometry();
    geometry.setIndex(new BufferAttribute(Uint32Array.from(this.stream.faces), 1));
    this.attach(geometry, { normals: true });
    return new Mesh(geometry, material);
  }

  play() {
    this.playing = true;
  }

  pause() {
    this.playing = false;
  }

  /** Show the frame on screen at `seconds` (the last frame whose time is <= it). */
  seek(seconds) {
    this.time = seconds;
    this._showFrame(this.frameAt(seconds));
  }

  /** Advance the clock by `deltaSeconds` when playing (call once per rendered frame). */
  update(deltaSeconds) {
    if (!this.playing) return;
    let time = this.time + deltaSeconds;
    const start = this.times[0];
    const end = this.times[this.frameCount - 1];
    if (time > end) {
      if (this.loop && this.duration > 0) time = start + ((time - start) % this.duration);
      else {
        time = end;
        this.playing = false;
      }
    }
    this.seek(time);
  }

  /** Index of the frame shown at `seconds` (STEP sampling of the frame times). */
  frameAt(seconds) {
    let low = 0;
    let high = this.frameCount - 1;
    while (low < high) {
      const middle = (low + high + 1) >> 1;
      if (this.times[middle] <= seconds) low = middle;
      else high = middle - 1;
    }
    return low;
  }

  _showFrame(index) {
    if (index === this.frame) return;
    this.stream.frame(index, this.positions);
    this.frame = index;
    for (const binding of this._bindings) this._refresh(binding);
  }

  _refresh({ geometry, normals }) {
    geometry.attributes.position.needsUpdate = true;
    if (normals) geometry.computeVertexNormals();
    geometry.computeBoundingBox();
    geometry.computeBoundingSphere();
  }
}
