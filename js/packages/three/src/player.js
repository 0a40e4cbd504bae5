// Streaming playback of a meshseq stream: one position buffer, refilled frame by frame.
//
// Morph targets hold every frame on the GPU at once (three.js packs them into a float
// texture of V * T * 16 bytes); this player holds ONE frame.  The decoder's
// `frame(t, out)` costs one frame when t follows the frame shown before; a seek decodes
// from the start of t's segment.  Either way its state is bounded by one key interval.
import { BufferAttribute, BufferGeometry, DynamicDrawUsage, Mesh, MeshStandardMaterial } from "three";
import { sequenceRanges, vertexNormals } from "@meshseq/extension";

/**
 * Plays a `StreamDecoder` (from `@meshseq/decoder`'s `openStream`) into three.js
 * geometries.  Every attached geometry's `position` attribute is a view into the one
 * frame buffer, so showing a frame updates all of them.  Time is per range (an
 * animation's frames, as the extension's `ranges` say; a raw stream is one range): the
 * frame shown at a time is the range's last frame whose key time is not after it.
 */
export class MSQPlayer {
  /**
   * @param {import("@meshseq/decoder").StreamDecoder} stream
   * @param {{ranges?: {frames: number, animation?: number, name?: string, start?: number}[],
   *   animations?: {name?: string}[], loop?: boolean}} [options]
   *   `ranges` as in the extension's sequence object (default: the whole stream, from 0 s),
   *   `animations` the glTF document's (for the ranges' clip names).
   */
  constructor(stream, { ranges = [{ frames: stream.frameCount, name: stream.meta?.name || "sequence" }], animations = [], loop = true } = {}) {
    this.stream = stream;
    this.loop = loop;
    this.vertexCount = stream.vertexCount;
    this.frameCount = stream.frameCount;
    this.ranges = sequenceRanges({ ranges }, Float64Array.from(stream.times), animations);
    this.positions = new Float32Array(3 * this.vertexCount);
    this.playing = false;
    this.frame = -1;
    this._bindings = [];
    this.select(0);
  }

  /** The selected range. */
  get range() {
    return this.ranges[this.rangeIndex];
  }

  /** Key time of the selected range's first frame (seconds). */
  get start() {
    return this.range.keys[0];
  }

  /** Seconds from the selected range's first key to its last (the closing key, if any). */
  get duration() {
    const { trackTimes } = this.range;
    return trackTimes[trackTimes.length - 1] - trackTimes[0];
  }

  /** Select range `index` and show its first frame. */
  select(index) {
    if (!this.ranges[index]) throw new RangeError(`MSQPlayer: no range ${index} (${this.ranges.length} ranges)`);
    this.rangeIndex = index;
    this.seek(this.start);
  }

  /**
   * Show vertices `[firstVertex, firstVertex + vertexCount)` of the stream in `geometry`:
   * its position attribute becomes a view of the frame buffer; with `normals` (default:
   * when it has a normal attribute) its normals are recomputed for every frame shown.
   * @param {BufferGeometry} geometry
   */
  attach(geometry, { firstVertex = 0, vertexCount = this.vertexCount - firstVertex, normals = geometry.hasAttribute("normal") && geometry.index !== null } = {}) {
    const view = this.positions.subarray(3 * firstVertex, 3 * (firstVertex + vertexCount));
    const attribute = new BufferAttribute(view, 3);
    attribute.setUsage(DynamicDrawUsage);
    geometry.setAttribute("position", attribute);
    if (normals) geometry.setAttribute("normal", new BufferAttribute(new Float32Array(view.length), 3).setUsage(DynamicDrawUsage));
    const binding = { geometry, normals };
    this._bindings.push(binding);
    this._refresh(binding);
    return geometry;
  }

  /** A Mesh of the whole stream (its faces, normals recomputed per frame). */
  createMesh(material = new MeshStandardMaterial({ color: 0xb0b8c8 })) {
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

  /** Show the selected range's frame at `seconds` (its times, clamped to the range). */
  seek(seconds) {
    this.time = seconds;
    const { keys, first } = this.range;
    let low = 0;
    let high = keys.length - 1;
    while (low < high) {
      const middle = (low + high + 1) >> 1;
      if (keys[middle] <= seconds) low = middle;
      else high = middle - 1;
    }
    this.showFrame(first + low);
  }

  /** Advance the clock by `deltaSeconds` when playing (call once per rendered frame). */
  update(deltaSeconds) {
    if (!this.playing) return;
    let offset = this.time + deltaSeconds - this.start;
    if (offset > this.duration) {
      if (this.loop && this.duration > 0) offset %= this.duration;
      else {
        offset = this.duration;
        this.playing = false;
      }
    }
    this.seek(this.start + offset);
  }

  /** Decode stream frame `index` into the frame buffer and refresh the geometries. */
  showFrame(index) {
    if (index === this.frame) return;
    this.stream.frame(index, this.positions);
    this.frame = index;
    for (const binding of this._bindings) this._refresh(binding);
  }

  _refresh({ geometry, normals }) {
    geometry.attributes.position.needsUpdate = true;
    if (normals) {
      vertexNormals(geometry.attributes.position.array, geometry.index.array, geometry.attributes.normal.array);
      geometry.attributes.normal.needsUpdate = true;
    }
    geometry.computeBoundingBox();
    geometry.computeBoundingSphere();
  }
}
