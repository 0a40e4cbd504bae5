// src/errors.ts
var MeshseqError = class extends Error {
  constructor(kind, message) {
    super(message);
    this.kind = kind;
    this.name = new.target.name;
  }
};
var NotAStreamError = class extends MeshseqError {
  constructor(message) {
    super("not-a-stream", message);
  }
};
var UnsupportedError = class extends MeshseqError {
  constructor(message) {
    super("unsupported", message);
  }
};
var CorruptStreamError = class extends MeshseqError {
  constructor(message) {
    super("corrupt", message);
  }
};
var LimitExceededError = class extends MeshseqError {
  constructor(message) {
    super("limit", message);
  }
};

// src/exact.ts
var TWO_32 = 4294967296;
function floorDiv(a, b) {
  return Math.floor(a / b);
}
function bitLength(x) {
  if (x < TWO_32) return 32 - Math.clz32(x);
  return 64 - Math.clz32(Math.floor(x / TWO_32));
}
function sign(x) {
  return Number(x > 0) - Number(x < 0);
}

// src/bytes.ts
var ByteReader = class {
  constructor(bytes, start, end, what) {
    this.bytes = bytes;
    this.pos = start;
    this.end = end;
    this.what = what;
    this.view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  }
  get remaining() {
    return this.end - this.pos;
  }
  need(n) {
    if (this.end - this.pos < n) throw new CorruptStreamError(`${this.what}: truncated`);
    const at = this.pos;
    this.pos += n;
    return at;
  }
  u8() {
    return this.bytes[this.need(1)];
  }
  u16() {
    return this.view.getUint16(this.need(2), true);
  }
  u32() {
    return this.view.getUint32(this.need(4), true);
  }
  /** A u64 as a number: exact below 2^53; above, a float no smaller than 2^53
   * (every u64 field is compared with the stream's length, far below 2^53). */
  u64() {
    const at = this.need(8);
    return this.view.getUint32(at, true) + this.view.getUint32(at + 4, true) * TWO_32;
  }
  f64() {
    return this.view.getFloat64(this.need(8), true);
  }
  take(n) {
    const at = this.need(n);
    return this.bytes.subarray(at, at + n);
  }
  /** LEB128, at most 10 bytes.  Exact below 2^53; a larger value (up to 2^70 - 1)
   * comes out rounded to float64, still above 2^53, so range checks stay exact. */
  varuint() {
    let value = 0;
    let scale = 1;
    for (let i = 0; i < 10; i++) {
      const b = this.u8();
      value += (b & 127) * scale;
      if ((b & 128) === 0) return value;
      scale *= 128;
    }
    throw new CorruptStreamError(`${this.what}: varuint longer than 10 bytes`);
  }
  /** Zig-zag: `z` even gives `z >> 1`, odd gives `-((z + 1) >> 1)`. */
  svarint() {
    const z = this.varuint();
    return z % 2 === 0 ? z / 2 : -(z + 1) / 2;
  }
};

// src/chunks.ts
var FLOAT32_MAX = 34028234663852886e22;
var MAX_VERTICES = 2 ** 26;
var MAX_FACES = 2 ** 27;
var MAX_FRAMES = 2 ** 24;
function reader(bytes, chunk) {
  return new ByteReader(bytes, chunk.start, chunk.end, chunk.type);
}
function endsHere(r, type) {
  if (r.remaining !== 0) throw new CorruptStreamError(`${type}: ${r.remaining} bytes after the last field`);
}
function inRange(value, lo, hi, what) {
  if (!(value >= lo && value <= hi)) throw new CorruptStreamError(`${what} ${value} outside ${lo} .. ${hi}`);
  return value;
}
function parseHead(bytes, chunk, major, minor) {
  const r = reader(bytes, chunk);
  const vertexCount = inRange(r.varuint(), 1, MAX_VERTICES, "HEAD n_vertices");
  const faceCount = inRange(r.varuint(), 0, MAX_FACES, "HEAD n_faces");
  const frameCount = inRange(r.varuint(), 1, MAX_FRAMES, "HEAD n_frames");
  const bits = inRange(r.u8(), 6, 16, "HEAD bits");
  const origin = [r.f64(), r.f64(), r.f64()];
  if (!origin.every(Number.isFinite)) throw new CorruptStreamError("HEAD origin is not finite");
  const step = r.f64();
  const maxOrigin = Math.max(...origin.map(Math.abs));
  if (!(Number.isFinite(step) && step > 0 && maxOrigin + 2 ** 30 * step <= FLOAT32_MAX)) {
    throw new CorruptStreamError(`HEAD step ${step} is not finite and positive with the grid inside float32`);
  }
  const timeMode = r.u8();
  let times = new Float64Array(0);
  let fps = null;
  if (timeMode === 0) {
    fps = r.f64();
    if (!(Number.isFinite(fps) && fps > 0)) throw new CorruptStreamError(`HEAD fps ${fps} is not finite and positive`);
  } else if (timeMode === 1) {
    if (r.remaining < 8 * frameCount) throw new CorruptStreamError("HEAD: truncated");
    times = new Float64Array(frameCount);
    for (let t = 0; t < frameCount; t++) {
      times[t] = r.f64();
      if (!Number.isFinite(times[t])) throw new CorruptStreamError("HEAD frame time is not finite");
      if (t > 0 && !(times[t] > times[t - 1])) throw new CorruptStreamError("HEAD frame times are not strictly increasing");
    }
  } else {
    throw new CorruptStreamError(`HEAD time_mode ${timeMode} (0 or 1)`);
  }
  const keyframeInterval = r.varuint();
  endsHere(r, "HEAD");
  return {
    major,
    minor,
    vertexCount,
    faceCount,
    frameCount,
    bits,
    origin,
    step,
    fps,
    times,
    keyframeInterval,
    segmentStarts: []
  };
}
function uniformTimes(header) {
  if (header.fps === null) return;
  header.times = new Float64Array(header.frameCount);
  for (let t = 0; t < header.frameCount; t++) header.times[t] = t / header.fps;
}
function parseFidx(bytes, chunk, frameCount) {
  const r = reader(bytes, chunk);
  const count = inRange(r.varuint(), 1, frameCount, "FIDX n_segments");
  const starts = [];
  for (let s = 0; s < count; s++) {
    const first = r.varuint();
    if (s === 0 ? first !== 0 : !(first > starts[s - 1] && first < frameCount)) {
      throw new CorruptStreamError(`FIDX first_frame ${first} of segment ${s} out of order or range`);
    }
    starts.push(first);
  }
  endsHere(r, "FIDX");
  return starts;
}
function patternKey(k, mask) {
  return k * 2 ** 28 + mask;
}
function parsePred(bytes, chunk, vertexCount) {
  const r = reader(bytes, chunk);
  const weightBits = r.u8();
  if (weightBits !== 12) throw new CorruptStreamError(`PRED weight_bits ${weightBits} (1.0 requires 12)`);
  const count = inRange(r.varuint(), 0, vertexCount, "PRED n_patterns");
  const weights = /* @__PURE__ */ new Map();
  let previousKey = -1;
  for (let i = 0; i < count; i++) {
    const k = inRange(r.varuint(), 1, 8, "PRED k");
    const mask = inRange(r.varuint(), 0, 2 ** (k * (k - 1) / 2) - 1, "PRED mask");
    const key = patternKey(k, mask);
    if (key <= previousKey) throw new CorruptStreamError("PRED keys are not strictly increasing");
    previousKey = key;
    const w = new Int32Array(k);
    for (let n = 0; n < k; n++) w[n] = inRange(r.svarint(), -(2 ** 15 - 1), 2 ** 15 - 1, "PRED weight");
    weights.set(key, w);
  }
  endsHere(r, "PRED");
  return { weightBits, weights };
}
var SUBMESH_KEYS = /* @__PURE__ */ new Set(["name", "mesh_name", "primitive", "vertex_start", "vertex_count", "face_start", "face_count"]);
function isPlainObject(x) {
  return typeof x === "object" && x !== null && !Array.isArray(x);
}
var MAX_META_DEPTH = 64;
function jsonDepth(bytes, start, end) {
  let depth = 0, deepest = 0, inString = false;
  for (let i = start; i < end; i++) {
    const c = bytes[i];
    if (inString) {
      if (c === 92) i += 1;
      else if (c === 34) inString = false;
    } else if (c === 34) {
      inString = true;
    } else if (c === 91 || c === 123) {
      deepest = Math.max(deepest, ++depth);
    } else if (c === 93 || c === 125) {
      depth -= 1;
    }
  }
  return deepest;
}
function parseMeta(bytes, chunk, vertexCount, faceCount) {
  if (jsonDepth(bytes, chunk.start, chunk.end) > MAX_META_DEPTH) {
    throw new LimitExceededError(`META nests arrays and objects deeper than ${MAX_META_DEPTH}`);
  }
  let json;
  try {
    json = JSON.parse(new TextDecoder("utf-8", { fatal: true, ignoreBOM: true }).decode(bytes.subarray(chunk.start, chunk.end)));
  } catch {
    throw new CorruptStreamError("META is not UTF-8 JSON");
  }
  if (!isPlainObject(json)) throw new CorruptStreamError("META is not a JSON object");
  const name = json.name ?? "";
  if (typeof name !== "string") throw new CorruptStreamError("META name is not a string");
  const list = json.submeshes ?? [];
  if (!Array.isArray(list)) throw new CorruptStreamError("META submeshes is not a list");
  const count = (x, what) => {
    if (typeof x !== "number" || !Number.isInteger(x) || x < 0) throw new CorruptStreamError(`META ${what} is not a non-negative integer`);
    return x;
  };
  const submeshes = list.map((s) => {
    if (!isPlainObject(s)) throw new CorruptStreamError("META sub-mesh is not an object");
    for (const key of Object.keys(s)) if (!SUBMESH_KEYS.has(key)) throw new CorruptStreamError(`META sub-mesh key ${JSON.stringify(key)}`);
    const primitive = s.primitive ?? 0;
    const meshName = s.mesh_name ?? "";
    if (typeof s.name !== "string" || typeof meshName !== "string") throw new CorruptStreamError("META sub-mesh name is not a string");
    if (typeof primitive !== "number" || !Number.isInteger(primitive)) throw new CorruptStreamError("META sub-mesh primitive is not an integer");
    const sub = {
      name: s.name,
      mesh_name: meshName,
      primitive,
      vertex_start: count(s.vertex_start, "vertex_start"),
      vertex_count: count(s.vertex_count, "vertex_count"),
      face_start: count(s.face_start, "face_start"),
      face_count: count(s.face_count, "face_count")
    };
    if (sub.vertex_start + sub.vertex_count > vertexCount || sub.face_start + sub.face_count > faceCount) {
      throw new CorruptStreamError("META sub-mesh range outside the sequence");
    }
    return sub;
  });
  return { name, submeshes };
}
function parseTool(bytes, chunk) {
  const r = reader(bytes, chunk);
  const references = inRange(r.varuint(), 2, 255, "TOOL references");
  endsHere(r, "TOOL");
  return references;
}
function parseResc(chunk) {
  if (chunk.end !== chunk.start) throw new CorruptStreamError(`RESC payload of ${chunk.end - chunk.start} bytes, must be empty`);
}
var BASE_PREVIOUS = 0;
var BASE_REFERENCE = 1;
var BASE_EXTRAPOLATION = 2;
var BASE_LOW_RANK = 3;
function parseShapeHeader(bytes, chunk, frameCount) {
  const r = reader(bytes, chunk);
  const K = inRange(r.varuint(), 1, 16, "SHAP n_shapes");
  const shapeBits = inRange(r.u8(), 0, 8, "SHAP shape_bits");
  const weightBits = inRange(r.u8(), 0, 16, "SHAP weight_bits");
  const weights = new Float64Array(frameCount * K);
  for (let t = 0; t < frameCount; t++) {
    for (let k = 0; k < K; k++) {
      const d = inRange(r.svarint(), -(2 ** 18), 2 ** 18, `SHAP frame ${t} weight difference`);
      const before = t >= 1 ? weights[(t - 1) * K + k] : 0, before2 = t >= 2 ? weights[(t - 2) * K + k] : 0;
      weights[t * K + k] = inRange(d + 2 * before - before2, -(2 ** 16), 2 ** 16, `SHAP frame ${t} weight`);
    }
  }
  return { shapeCount: K, shapeBits, weightBits, weights, codedStart: r.pos, codedEnd: chunk.end };
}
function parseSegmentHeader(bytes, chunk, firstFrame, frameCount, index, references, lowRank = false, rotation = false) {
  const r = reader(bytes, chunk);
  const first = r.varuint();
  if (first !== firstFrame) throw new CorruptStreamError(`SEGM ${index} first_frame ${first}, FIDX says ${firstFrame}`);
  const count = r.varuint();
  if (count !== frameCount) throw new CorruptStreamError(`SEGM ${index} frame_count ${count}, FIDX says ${frameCount}`);
  const bases = new Uint8Array(frameCount - 1);
  const distances = new Uint8Array(frameCount - 1).fill(1);
  const stages = new Uint8Array(frameCount - 1);
  if (references === null) {
    const modes2 = r.take(frameCount - 1);
    for (const mode of modes2) if (mode > 2) throw new CorruptStreamError(`SEGM ${index} error-prediction mode ${mode}`);
    return { firstFrame, frameCount, modes: modes2, bases, distances, stages, codedStart: r.pos, codedEnd: chunk.end };
  }
  const modes = new Uint8Array(frameCount - 1);
  for (let i = 1; i < frameCount; i++) {
    const byte = r.u8();
    const mode = byte & 3, base = byte >> 2 & 3, stage = rotation ? byte >> 4 & 3 : 0;
    if (byte >> (rotation ? 6 : 4) !== 0 || mode === 3 || base === BASE_LOW_RANK && !lowRank || stage === 3) {
      throw new CorruptStreamError(`SEGM ${index} frame ${i}: mode byte ${byte}`);
    }
    if (stage !== 0 && (base !== BASE_PREVIOUS || i < 2)) {
      throw new CorruptStreamError(`SEGM ${index} frame ${i}: a rotation first stage needs the previous frame as base and two decoded frames`);
    }
    stages[i - 1] = stage;
    modes[i - 1] = mode;
    bases[i - 1] = base;
    if (base === BASE_REFERENCE) {
      distances[i - 1] = inRange(r.u8(), 2, Math.min(references, i), `SEGM ${index} frame ${i} reference distance`);
    } else if (base === BASE_EXTRAPOLATION && i < 2) {
      throw new CorruptStreamError(`SEGM ${index} frame ${i}: extrapolation needs two decoded frames`);
    }
  }
  return { firstFrame, frameCount, modes, bases, distances, stages, codedStart: r.pos, codedEnd: chunk.end };
}

// src/rangecoder.ts
var SIGN_BIT = 2147483648 | 0;
function probabilities(size) {
  return new Uint16Array(size).fill(2048);
}
function twoRateTable(size) {
  return { a: new Uint16Array(size).fill(32768), b: new Uint16Array(size).fill(32768), n: new Uint8Array(size) };
}
var RangeDecoder = class {
  /** `init()` on `bytes[start, end)`. */
  constructor(bytes, start, end, what) {
    this.range = -1;
    // 0xFFFFFFFF
    this.code = 0;
    this.bytes = bytes;
    this.pos = start;
    this.end = end;
    this.what = what;
    for (let i = 0; i < 4; i++) this.code = this.code << 8 | this.byte();
  }
  byte() {
    if (this.pos >= this.end) throw new CorruptStreamError(`${this.what}: range-coded data ends early`);
    return this.bytes[this.pos++];
  }
  /** `normalise()`: while range < 2^24 (unsigned), shift in a byte. */
  normalise() {
    while (this.range >>> 0 < 16777216) {
      this.range <<= 8;
      this.code = this.code << 8 | this.byte();
    }
  }
  /** `decode_bit(p)` with `p = probs[i]`, updated in place. */
  bit(probs, i) {
    const p = probs[i];
    const bound = Math.imul(this.range >>> 12, p);
    let bit;
    if ((this.code ^ SIGN_BIT) < (bound ^ SIGN_BIT)) {
      this.range = bound;
      probs[i] = p + (4096 - p >>> 5);
      bit = 0;
    } else {
      this.code = this.code - bound | 0;
      this.range = this.range - bound | 0;
      probs[i] = p - (p >>> 5);
      bit = 1;
    }
    if (this.range >>> 0 < 16777216) this.normalise();
    return bit;
  }
  /** Section 16.2's `decode_bit2(v)` with `v = table[i]`, updated in place. */
  bit2(table2, i) {
    const a = table2.a[i], b = table2.b[i], n = table2.n[i];
    const bound = Math.imul(this.range >>> 12, a + b >> 5);
    const fast = n < 3 ? n + 1 : 4, slow = n + 1;
    let bit;
    if ((this.code ^ SIGN_BIT) < (bound ^ SIGN_BIT)) {
      this.range = bound;
      table2.a[i] = a + (65536 - a >> fast);
      table2.b[i] = b + (65536 - b >> slow);
      bit = 0;
    } else {
      this.code = this.code - bound | 0;
      this.range = this.range - bound | 0;
      table2.a[i] = a - (a >> fast);
      table2.b[i] = b - (b >> slow);
      bit = 1;
    }
    if (n < 6) table2.n[i] = n + 1;
    if (this.range >>> 0 < 16777216) this.normalise();
    return bit;
  }
  /** `decode_direct(n)`: `n` equiprobable bits, most significant first.  The value is
   * built by doubling in float64, exact for the up to 45 bits the spec reads at once. */
  direct(n) {
    let v = 0;
    for (let i = 0; i < n; i++) {
      this.range >>>= 1;
      let b = 0;
      if ((this.code ^ SIGN_BIT) >= (this.range ^ SIGN_BIT)) {
        this.code = this.code - this.range | 0;
        b = 1;
      }
      v = v * 2 + b;
      if (this.range < 16777216) this.normalise();
    }
    return v;
  }
};

// src/connectivity.ts
var KEEP_FACE_ORDER = 1;
var PERMUTATION_DELTA = 2;
var FACE_ORDER_DELTA = 4;
var KNOWN_FLAGS = KEEP_FACE_ORDER | PERMUTATION_DELTA | FACE_ORDER_DELTA;
var EG_MAX_PREFIX = 40;
function corrupt(message) {
  throw new CorruptStreamError(`CONN: ${message}`);
}
var Symbols = class {
  constructor(rc) {
    this.component = probabilities(1);
    this.op = probabilities(6);
    this.valence = probabilities(48);
    this.valenceTail = probabilities(32);
    this.dummy = probabilities(32);
    this.offset = probabilities(32);
    this.depth = probabilities(32);
    this.freeA = probabilities(32);
    this.vdMag = probabilities(32);
    this.vdSign = probabilities(1);
    this.fdMag = probabilities(32);
    this.fdSign = probabilities(1);
    this.rot = probabilities(2);
    this.valenceContext = 1;
    this.rc = rc;
  }
  /** `EG(T)`: up to 40 prefix decisions, so at most 2^41 - 2. */
  expGolomb(table2) {
    let n = 0;
    while (this.rc.bit(table2, Math.min(n, 31)) === 1) {
      n += 1;
      if (n > EG_MAX_PREFIX) corrupt("exp-Golomb prefix longer than 40");
    }
    return 2 ** n - 1 + this.rc.direct(n);
  }
  signed(mag, signTable) {
    const m = this.expGolomb(mag);
    return m > 0 && this.rc.bit(signTable, 0) === 1 ? -m : m;
  }
  nextValence() {
    const base = 16 * this.valenceContext;
    let node = 1;
    for (let i = 0; i < 4; i++) node = 2 * node + this.rc.bit(this.valence, base + node);
    let v = node - 16;
    if (v === 15) v += this.expGolomb(this.valenceTail);
    const valence = v + 2;
    this.valenceContext = valence < 6 ? 0 : valence === 6 ? 1 : 2;
    return valence;
  }
  /** `OP(ctx)`: 0 ADD, 1 DUMMY, 2 SPLIT, 3 MERGE. */
  operation(ctx) {
    if (this.rc.bit(this.op, 3 * ctx) === 0) return 0;
    if (this.rc.bit(this.op, 3 * ctx + 1) === 0) return 1;
    if (this.rc.bit(this.op, 3 * ctx + 2) === 0) return 2;
    return 3;
  }
  rotation() {
    return this.rc.bit(this.rot, 0) === 0 ? 0 : 1 + this.rc.bit(this.rot, 1);
  }
};
var Traversal = class {
  constructor(sym, vertexCount, faceCount) {
    this.walked = 0;
    // Slots, in growable parallel arrays.  `free` is float64: a valence read through
    // the exp-Golomb tail reaches 2^41.
    this.slotCount = 0;
    this.vert = new Int32Array(64);
    this.prv = new Int32Array(64);
    this.nxt = new Int32Array(64);
    this.free = new Float64Array(64);
    this.alive = new Uint8Array(64);
    /** Emitted triangles as vertex ids, three entries each. */
    this.emitted = new Int32Array(192);
    this.emittedCount = 0;
    this.realCount = 0;
    this.dummyCount = 0;
    this.current = { head: 0, length: 0 };
    this.stack = [];
    this.sym = sym;
    this.vertexCount = vertexCount;
    this.faceCount = faceCount;
    this.faceCap = 4 * faceCount;
    this.budget = 8 * (vertexCount + faceCount) + 65536;
    this.refs = new Int32Array(vertexCount);
  }
  newSlot(vert, free) {
    if (this.slotCount === this.vert.length) {
      const grow = (a) => {
        const b = new a.constructor(a.length * 2);
        b.set(a);
        return b;
      };
      this.vert = grow(this.vert);
      this.prv = grow(this.prv);
      this.nxt = grow(this.nxt);
      this.free = grow(this.free);
      this.alive = grow(this.alive);
    }
    const s = this.slotCount++;
    this.vert[s] = vert;
    this.free[s] = free;
    this.alive[s] = 1;
    return s;
  }
  appendFace(a, b, c) {
    if (this.emittedCount + 3 > this.emitted.length) {
      const grown = new Int32Array(this.emitted.length * 2);
      grown.set(this.emitted);
      this.emitted = grown;
    }
    this.emitted[this.emittedCount++] = a;
    this.emitted[this.emittedCount++] = b;
    this.emitted[this.emittedCount++] = c;
  }
  get faceTotal() {
    return this.emittedCount / 3;
  }
  use(s) {
    this.free[s] -= 1;
    if (this.free[s] < 0) corrupt("a vertex uses more edges than its valence");
  }
  emit(a, b, c) {
    const va = this.vert[a], vb = this.vert[b], vc = this.vert[c];
    if (va === vb || vb === vc || va === vc) corrupt("a face with a repeated vertex");
    this.appendFace(va, vb, vc);
  }
  newReal(ref) {
    if (this.realCount === this.vertexCount) corrupt("more vertices than HEAD's n_vertices");
    const r = this.realCount++;
    this.refs[r] = ref;
    return r;
  }
  walk(start, offset, n) {
    const back = n - offset;
    this.walked += Math.min(offset, back);
    if (this.walked > this.budget) throw new LimitExceededError("CONN: traversal exceeds its walk budget");
    let s = start;
    if (offset <= back) for (let i = 0; i < offset; i++) s = this.nxt[s];
    else for (let i = 0; i < back; i++) s = this.prv[s];
    return s;
  }
  closeList(candidates, list) {
    const queue = candidates;
    for (let qi = 0; qi < queue.length && list.length > 0; qi++) {
      const v = queue[qi];
      if (!this.alive[v] || this.free[v] !== 0) continue;
      const p = this.prv[v], n = this.nxt[v];
      this.emit(v, p, n);
      this.alive[v] = 0;
      if (list.length === 3) {
        if (this.free[p] !== 0 || this.free[n] !== 0) corrupt("a closing triangle leaves free edges");
        this.alive[p] = 0;
        this.alive[n] = 0;
        list.length = 0;
        return;
      }
      this.nxt[p] = n;
      this.prv[n] = p;
      list.length -= 1;
      if (list.head === v) list.head = n;
      this.use(p);
      this.use(n);
      queue.push(p, n);
    }
  }
  close(candidates) {
    this.closeList(candidates, this.current);
    while (this.current.length === 0 && this.stack.length > 0) this.current = this.stack.pop();
  }
  /** JOIN: the face from the focus to slot `s`; returns slot B (slot A is `s`). */
  join(s, freeA) {
    const f = this.current.head, p = this.prv[f];
    if (!(freeA >= 0 && freeA <= this.free[s] - 2)) corrupt("free_a out of range");
    this.emit(f, p, s);
    const b = this.newSlot(this.vert[s], this.free[s] - 2 - freeA);
    this.free[s] = freeA;
    const nb = this.nxt[s];
    this.nxt[s] = f;
    this.prv[f] = s;
    this.prv[b] = p;
    this.nxt[b] = nb;
    this.nxt[p] = b;
    this.prv[nb] = b;
    this.use(f);
    this.use(p);
    return b;
  }
  insert(x, valence) {
    const f = this.current.head, p = this.prv[f];
    this.appendFace(this.vert[f], this.vert[p], x);
    const t = this.newSlot(x, valence - 2);
    this.prv[t] = p;
    this.nxt[t] = f;
    this.nxt[p] = t;
    this.prv[f] = t;
    this.current.length += 1;
    this.use(f);
    this.use(p);
    this.close([f, p, t]);
  }
  split(offset, freeA) {
    const n = this.current.length;
    if (!(offset >= 2 && offset <= n - 3)) corrupt("SPLIT offset out of range");
    const f = this.current.head, p = this.prv[f];
    const a = this.walk(f, offset, n);
    const b = this.join(a, freeA);
    const second = { head: b, length: n - offset };
    this.closeList([b, p], second);
    if (second.length > 0) this.stack.push(second);
    this.current.length = offset + 1;
    this.close([f, a]);
  }
  merge(depth, offset, freeA) {
    if (!(depth >= 0 && depth < this.stack.length)) corrupt("MERGE depth out of range");
    const [other] = this.stack.splice(this.stack.length - 1 - depth, 1);
    if (!(offset >= 0 && offset < other.length)) corrupt("MERGE offset out of range");
    const f = this.current.head, p = this.prv[f];
    const a = this.walk(other.head, offset, other.length);
    const b = this.join(a, freeA);
    this.current.length += other.length + 1;
    this.close([f, p, a, b]);
  }
  /** 5.4: every component, until the COMPONENT decision is 0. */
  run() {
    const sym = this.sym, rc = sym.rc;
    while (rc.bit(sym.component, 0) === 1) {
      if (this.faceTotal >= this.faceCap) corrupt("more faces than 4 x n_faces");
      const d0 = sym.nextValence(), d1 = sym.nextValence(), d2 = sym.nextValence();
      const a = this.newReal(-1), b = this.newReal(a), c = this.newReal(a);
      const s0 = this.newSlot(a, d0 - 2), s1 = this.newSlot(b, d1 - 2), s2 = this.newSlot(c, d2 - 2);
      this.nxt[s0] = s1;
      this.nxt[s1] = s2;
      this.nxt[s2] = s0;
      this.prv[s0] = s2;
      this.prv[s1] = s0;
      this.prv[s2] = s1;
      this.appendFace(a, b, c);
      this.current = { head: s0, length: 3 };
      this.close([s0, s1, s2]);
      while (this.current.length > 0) {
        const f = this.current.head, p = this.prv[f];
        const op = sym.operation(this.free[f] === 1 ? 0 : 1);
        if (op === 0) {
          const x = this.newReal(this.vert[p] >= 0 ? this.vert[p] : this.vert[f]);
          this.insert(x, sym.nextValence());
        } else if (op === 1) {
          this.dummyCount += 1;
          if (this.dummyCount > this.faceCount) corrupt("more dummy vertices than faces");
          this.insert(-this.dummyCount, sym.expGolomb(sym.dummy) + 3);
        } else if (op === 2) {
          const offset = sym.expGolomb(sym.offset) + 2;
          this.split(offset, sym.expGolomb(sym.freeA));
        } else {
          const depth = sym.expGolomb(sym.depth);
          const offset = sym.expGolomb(sym.offset);
          this.merge(depth, offset, sym.expGolomb(sym.freeA));
        }
        if (this.faceTotal > this.faceCap) corrupt("more faces than 4 x n_faces");
      }
    }
  }
};
function rotateSmallest(faces, i) {
  const a = faces[3 * i], b = faces[3 * i + 1], c = faces[3 * i + 2];
  const less = (x0, x1, x2, y0, y1, y2) => x0 < y0 || x0 === y0 && (x1 < y1 || x1 === y1 && x2 < y2);
  let r0 = a, r1 = b, r2 = c;
  if (less(b, c, a, r0, r1, r2)) {
    r0 = b;
    r1 = c;
    r2 = a;
  }
  if (less(c, a, b, r0, r1, r2)) {
    r0 = c;
    r1 = a;
    r2 = b;
  }
  faces[3 * i] = r0;
  faces[3 * i + 1] = r1;
  faces[3 * i + 2] = r2;
}
function canonical(faces) {
  const count = faces.length / 3;
  for (let i = 0; i < count; i++) rotateSmallest(faces, i);
  const idx = new Uint32Array(count);
  for (let i = 0; i < count; i++) idx[i] = i;
  idx.sort((x, y) => faces[3 * x] - faces[3 * y] || faces[3 * x + 1] - faces[3 * y + 1] || faces[3 * x + 2] - faces[3 * y + 2]);
  const sorted = new Uint32Array(faces.length);
  for (let i = 0; i < count; i++) sorted.set(faces.subarray(3 * idx[i], 3 * idx[i] + 3), 3 * i);
  return sorted;
}
function decodeConnectivity(bytes, start, end, vertexCount, faceCount) {
  if (end - start < 1) corrupt("empty payload");
  const flags = bytes[start];
  if (flags & ~KNOWN_FLAGS) corrupt(`reserved flag bits set (0x${flags.toString(16)})`);
  if (flags & FACE_ORDER_DELTA && !(flags & KEEP_FACE_ORDER)) corrupt("FACE_ORDER_DELTA without KEEP_FACE_ORDER");
  const sym = new Symbols(new RangeDecoder(bytes, start + 1, end, "CONN"));
  const rc = sym.rc;
  const traversal = new Traversal(sym, vertexCount, faceCount);
  traversal.run();
  const emitted = traversal.emitted;
  const valenceCoded = [];
  for (let i = 0; i < traversal.emittedCount; i += 3) {
    if (emitted[i] >= 0 && emitted[i + 1] >= 0 && emitted[i + 2] >= 0) valenceCoded.push(emitted[i], emitted[i + 1], emitted[i + 2]);
  }
  const tCount = valenceCoded.length / 3;
  if (tCount > faceCount) corrupt("more valence-coded faces than n_faces");
  const visited = traversal.realCount;
  const wV = bitLength(vertexCount - 1);
  const used = new Uint8Array(vertexCount);
  const order = new Int32Array(vertexCount);
  const refs = traversal.refs;
  for (let r = 0; r < visited; r++) {
    let v;
    if (flags & PERMUTATION_DELTA) {
      const base = refs[r] >= 0 ? order[refs[r]] : r > 0 ? order[r - 1] : 0;
      v = base + sym.signed(sym.vdMag, sym.vdSign);
    } else {
      v = rc.direct(wV);
    }
    if (!(v >= 0 && v < vertexCount) || used[v]) corrupt("vertex index out of range or repeated");
    order[r] = v;
    used[v] = 1;
  }
  for (let v = 0, r = visited; v < vertexCount; v++) if (!used[v]) order[r++] = v;
  const faces = new Uint32Array(3 * faceCount);
  for (let i = 0; i < valenceCoded.length; i++) faces[i] = order[valenceCoded[i]];
  for (let i = valenceCoded.length; i < faces.length; i++) {
    const rank = rc.direct(wV);
    if (rank >= vertexCount) corrupt("fallback face rank out of range");
    faces[i] = order[rank];
  }
  const canon = canonical(faces);
  if (!(flags & KEEP_FACE_ORDER)) return { faces: canon, order };
  const wF = bitLength(Math.max(faceCount - 1, 0));
  const taken = new Uint8Array(faceCount);
  const out = new Uint32Array(3 * faceCount);
  let prev = -1;
  for (let i = 0; i < faceCount; i++) {
    const pos = flags & FACE_ORDER_DELTA ? prev + 1 + sym.signed(sym.fdMag, sym.fdSign) : rc.direct(wF);
    if (!(pos >= 0 && pos < faceCount)) corrupt("face position out of range");
    const k = sym.rotation();
    if (taken[pos]) corrupt("two faces at the same position");
    taken[pos] = 1;
    for (let e = 0; e < 3; e++) out[3 * i + e] = canon[3 * pos + (k + e) % 3];
    prev = pos;
  }
  return { faces: out, order };
}

// src/crc32.ts
var table;
function crcTable() {
  if (table) return table;
  table = new Uint32Array(256);
  for (let n = 0; n < 256; n++) {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 3988292384 ^ c >>> 1 : c >>> 1;
    table[n] = c >>> 0;
  }
  return table;
}
function crc32(bytes, start = 0, end = bytes.length) {
  const t = crcTable();
  let c = 4294967295;
  for (let i = start; i < end; i++) c = t[(c ^ bytes[i]) & 255] ^ c >>> 8;
  return (c ^ 4294967295) >>> 0;
}

// src/container.ts
var MAGIC = [137, 77, 83, 81, 13, 10, 26, 10];
var MAX_CHUNKS = 2 ** 20;
var TABLE_ENTRY_BYTES = 28;
var REQUIRED = 1;
var KNOWN_TYPES = /* @__PURE__ */ new Set(["HEAD", "CONN", "PRED", "FIDX", "TOOL", "RESC", "SHAP", "ROTN", "META", "SEGM"]);
function parseContainer(bytes) {
  if (bytes.length === 0) throw new NotAStreamError("empty input: not a meshseq stream");
  for (let i = 0; i < MAGIC.length; i++) {
    if (i >= bytes.length) throw new CorruptStreamError("stream truncated inside the magic");
    if (bytes[i] !== MAGIC[i]) throw new NotAStreamError("not a meshseq stream (bad magic)");
  }
  const r = new ByteReader(bytes, MAGIC.length, bytes.length, "container");
  const major = r.u8();
  const minor = r.u8();
  if (major !== 1) throw new UnsupportedError(`unsupported major version ${major} (this decoder implements 1)`);
  r.u16();
  const count = r.u32();
  if (count === 0) throw new CorruptStreamError("chunk_count is 0");
  if (count > MAX_CHUNKS) throw new LimitExceededError(`chunk_count ${count} exceeds 2^20`);
  if (r.remaining < count * TABLE_ENTRY_BYTES + 4) throw new CorruptStreamError("stream truncated inside the chunk table");
  const entries = [];
  for (let i = 0; i < count; i++) {
    const type = String.fromCharCode(...r.take(4));
    entries.push({ type, flags: r.u32(), offset: r.u64(), length: r.u64(), crc: r.u32() });
  }
  const tableEnd = r.pos;
  if (r.u32() !== crc32(bytes, 0, tableEnd)) throw new CorruptStreamError("chunk table CRC mismatch");
  let expected = r.pos;
  for (const e of entries) {
    if (e.offset !== expected) throw new CorruptStreamError(`${e.type} payload does not start where the previous one ends`);
    if (e.length > bytes.length - expected) throw new CorruptStreamError(`${e.type} payload extends past the end of the stream`);
    expected += e.length;
  }
  if (expected !== bytes.length) throw new CorruptStreamError("bytes after the last payload");
  for (const e of entries) {
    if (crc32(bytes, e.offset, e.offset + e.length) !== e.crc) throw new CorruptStreamError(`${e.type} payload CRC mismatch`);
  }
  const known = { HEAD: [], CONN: [], PRED: [], FIDX: [], TOOL: [], RESC: [], SHAP: [], ROTN: [], META: [], SEGM: [] };
  for (const e of entries) {
    if (KNOWN_TYPES.has(e.type)) known[e.type].push({ type: e.type, start: e.offset, end: e.offset + e.length });
    else if (e.flags & REQUIRED) throw new UnsupportedError(`unknown required chunk ${JSON.stringify(e.type)}`);
  }
  for (const type of ["HEAD", "CONN", "PRED", "FIDX"]) {
    if (known[type].length !== 1) throw new CorruptStreamError(`${known[type].length} ${type} chunks (exactly one required)`);
  }
  for (const type of ["TOOL", "RESC", "SHAP", "ROTN", "META"]) {
    if (known[type].length > 1) throw new CorruptStreamError(`${known[type].length} ${type} chunks (at most one allowed)`);
  }
  return {
    major,
    minor,
    head: known.HEAD[0],
    conn: known.CONN[0],
    pred: known.PRED[0],
    fidx: known.FIDX[0],
    tool: known.TOOL[0] ?? null,
    resc: known.RESC[0] ?? null,
    shap: known.SHAP[0] ?? null,
    rotn: known.ROTN[0] ?? null,
    meta: known.META[0] ?? null,
    segments: known.SEGM
  };
}

// src/topology.ts
var MAX_NEIGHBOURS = 8;
var MAX_RING = 8;
function rings(lower, vertexCount) {
  const higher = new Int32Array(vertexCount + 1);
  for (let n2 = 0; n2 < lower.list.length; n2++) higher[lower.list[n2] + 1] += 1;
  for (let j = 0; j < vertexCount; j++) higher[j + 1] += higher[j];
  const fill = higher.slice(0, vertexCount);
  const up = new Int32Array(lower.list.length);
  for (let j = 0; j < vertexCount; j++) {
    for (let n2 = lower.start[j]; n2 < lower.start[j + 1]; n2++) up[fill[lower.list[n2]]++] = j;
  }
  const start = new Int32Array(vertexCount + 1);
  const list = new Int32Array(2 * lower.list.length);
  let n = 0;
  for (let j = 0; j < vertexCount; j++) {
    start[j] = n;
    let skip = lower.start[j + 1] - lower.start[j] + higher[j + 1] - higher[j] - MAX_RING;
    for (let i = lower.start[j]; i < lower.start[j + 1]; i++) if (skip-- <= 0) list[n++] = lower.list[i];
    for (let i = higher[j]; i < higher[j + 1]; i++) if (skip-- <= 0) list[n++] = up[i];
  }
  start[vertexCount] = n;
  return { start, list: list.slice(0, n) };
}
function lowerNeighbours(faceRanks, vertexCount) {
  const counts = new Int32Array(vertexCount + 1);
  const sides = (visit) => {
    for (let i = 0; i < faceRanks.length; i += 3) {
      for (let e = 0; e < 3; e++) {
        const x = faceRanks[i + e], y = faceRanks[i + (e + 1) % 3];
        if (x !== y) visit(Math.min(x, y), Math.max(x, y));
      }
    }
  };
  sides((_lo, hi) => {
    counts[hi + 1] += 1;
  });
  for (let j = 0; j < vertexCount; j++) counts[j + 1] += counts[j];
  const fill = counts.slice(0, vertexCount);
  const raw = new Int32Array(counts[vertexCount]);
  sides((lo, hi) => {
    raw[fill[hi]++] = lo;
  });
  const start = new Int32Array(vertexCount + 1);
  let n = 0;
  for (let j = 0; j < vertexCount; j++) {
    const seg = raw.subarray(counts[j], counts[j + 1]);
    if (seg.length > 1) seg.sort();
    start[j] = n;
    for (let i = 0; i < seg.length; i++) if (i === 0 || seg[i] !== seg[i - 1]) raw[n++] = seg[i];
  }
  start[vertexCount] = n;
  return { start, list: raw.slice(0, n) };
}
function contains(list, from, to, x) {
  let lo = from, hi = to;
  while (lo < hi) {
    const mid = lo + hi >>> 1;
    if (list[mid] < x) lo = mid + 1;
    else hi = mid;
  }
  return lo < to && list[lo] === x;
}
function countingSort(items, key, size) {
  const start = new Int32Array(size + 1);
  for (let i = 0; i < items.length; i++) start[key[items[i]] + 1] += 1;
  for (let k = 0; k < size; k++) start[k + 1] += start[k];
  const out = new Int32Array(items.length);
  for (let i = 0; i < items.length; i++) out[start[key[items[i]]]++] = items[i];
  return out;
}
function sortTriples(raw, from, to) {
  const before = (i, j) => raw[i] - raw[j] || raw[i + 1] - raw[j + 1] || raw[i + 2] - raw[j + 2];
  if (to - from <= 16) {
    for (let i = from + 1; i < to; i++) {
      const x = raw[3 * i], y = raw[3 * i + 1], z = raw[3 * i + 2];
      let k = i - 1;
      for (; k >= from && (raw[3 * k] - x || raw[3 * k + 1] - y || raw[3 * k + 2] - z) > 0; k--) {
        raw[3 * k + 3] = raw[3 * k];
        raw[3 * k + 4] = raw[3 * k + 1];
        raw[3 * k + 5] = raw[3 * k + 2];
      }
      raw[3 * k + 3] = x;
      raw[3 * k + 4] = y;
      raw[3 * k + 5] = z;
    }
    return;
  }
  const order = Array.from({ length: to - from }, (_, i) => 3 * (from + i)).sort(before);
  const copy = order.flatMap((i) => [raw[i], raw[i + 1], raw[i + 2]]);
  raw.set(copy, 3 * from);
}
function checkParallelogramWork(sorted, lo, hi, vertexCount, faceCount) {
  const limit = 16 * (vertexCount + faceCount) + 65536;
  let work = 0, run = 0;
  for (let i = 0; i < sorted.length; i++) {
    const s = sorted[i], t = sorted[i - 1];
    run = i > 0 && lo[s] === lo[t] && hi[s] === hi[t] ? run + 1 : 1;
    work += 2 * run - 1;
    if (work > limit) throw new LimitExceededError(`faces sharing edges: parallelogram work above 16 (V + F) + 65536 = ${limit}`);
  }
}
function parallelograms(faceRanks, vertexCount) {
  let properCount = 0;
  const proper = new Int32Array(faceRanks.length / 3);
  for (let f = 0; f < proper.length; f++) {
    const x = faceRanks[3 * f], y = faceRanks[3 * f + 1], z = faceRanks[3 * f + 2];
    if (x !== y && y !== z && x !== z) proper[properCount++] = f;
  }
  const n = 3 * properCount;
  const lo = new Int32Array(n), hi = new Int32Array(n), third = new Int32Array(n), face = new Int32Array(n);
  for (let i = 0; i < properCount; i++) {
    const f = proper[i];
    for (let e = 0; e < 3; e++) {
      const x = faceRanks[3 * f + e], y = faceRanks[3 * f + (e + 1) % 3];
      lo[3 * i + e] = Math.min(x, y);
      hi[3 * i + e] = Math.max(x, y);
      third[3 * i + e] = faceRanks[3 * f + (e + 2) % 3];
      face[3 * i + e] = f;
    }
  }
  const identity = new Int32Array(n);
  for (let i = 0; i < n; i++) identity[i] = i;
  const sorted = countingSort(countingSort(identity, hi, vertexCount), lo, vertexCount);
  checkParallelogramWork(sorted, lo, hi, vertexCount, faceRanks.length / 3);
  const sideStart = new Int32Array(vertexCount + 1);
  for (let i = 0; i < n; i++) sideStart[lo[i] + 1] += 1;
  for (let v = 0; v < vertexCount; v++) sideStart[v + 1] += sideStart[v];
  const firstSide = (a, b) => {
    let l = sideStart[a], h = sideStart[a + 1];
    while (l < h) {
      const mid = l + h >>> 1;
      if (hi[sorted[mid]] < b) l = mid + 1;
      else h = mid;
    }
    return l;
  };
  const start = new Int32Array(vertexCount + 1);
  let raw = new Int32Array(0);
  const fill = new Int32Array(vertexCount);
  for (let pass = 0; pass < 2; pass++) {
    for (let i = 0; i < properCount; i++) {
      const f = proper[i];
      const x = faceRanks[3 * f], y = faceRanks[3 * f + 1], z = faceRanks[3 * f + 2];
      const v = Math.max(x, y, z), a = Math.min(x, y, z), b = x + y + z - v - a;
      const end = sideStart[a + 1];
      for (let k = firstSide(a, b); k < end && hi[sorted[k]] === b; k++) {
        const g = sorted[k];
        if (face[g] === f || third[g] >= v) continue;
        if (pass === 0) {
          start[v + 1] += 1;
        } else {
          const at = 3 * fill[v]++;
          raw[at] = a;
          raw[at + 1] = b;
          raw[at + 2] = third[g];
        }
      }
    }
    if (pass === 0) {
      for (let v = 0; v < vertexCount; v++) start[v + 1] += start[v];
      fill.set(start.subarray(0, vertexCount));
      raw = new Int32Array(3 * start[vertexCount]);
    }
  }
  let kept = 0;
  for (let v = 0; v < vertexCount; v++) {
    const from = start[v], to = start[v + 1];
    start[v] = kept;
    sortTriples(raw, from, to);
    for (let i = from; i < to; i++) {
      const t = 3 * i, u = t - 3;
      if (i > from && raw[u] === raw[t] && raw[u + 1] === raw[t + 1] && raw[u + 2] === raw[t + 2]) continue;
      raw[3 * kept] = raw[t];
      raw[3 * kept + 1] = raw[t + 1];
      raw[3 * kept + 2] = raw[t + 2];
      kept += 1;
    }
  }
  start[vertexCount] = kept;
  return { start, list: raw.slice(0, 3 * kept) };
}
function deriveTopology(faces, order) {
  const vertexCount = order.length;
  const rank = new Int32Array(vertexCount);
  for (let r = 0; r < vertexCount; r++) rank[order[r]] = r;
  const faceRanks = Int32Array.from(faces, (v) => rank[v]);
  const lower = lowerNeighbours(faceRanks, vertexCount);
  const neighbourStart = new Int32Array(vertexCount + 1);
  const neighbours = new Int32Array(lower.list.length);
  let count = 0;
  const keys = new Float64Array(vertexCount);
  for (let j = 0; j < vertexCount; j++) {
    neighbourStart[j] = count;
    const from = Math.max(lower.start[j], lower.start[j + 1] - MAX_NEIGHBOURS), to = lower.start[j + 1];
    const k = to - from;
    let mask = 0, bit = 1;
    for (let m = from; m < to; m++) {
      for (let n = m + 1; n < to; n++) {
        const um = lower.list[m], un = lower.list[n];
        if (contains(lower.list, lower.start[un], lower.start[un + 1], um)) mask += bit;
        bit *= 2;
      }
      neighbours[count++] = lower.list[m];
    }
    keys[j] = patternKey(k, mask);
  }
  neighbourStart[vertexCount] = count;
  const p = parallelograms(faceRanks, vertexCount);
  const ring = rings(lower, vertexCount);
  return {
    vertexCount,
    neighbourStart,
    neighbours: neighbours.slice(0, count),
    keys,
    candidateStart: p.start,
    candidates: p.list,
    ringStart: ring.start,
    ring: ring.list
  };
}

// src/rotation.ts
var STAGE_LINEAR = 0;
var STAGE_ROTATION = 1;
var STAGE_ADAPTIVE = 2;
var FRAME_BITS = 14;
var SCALE = Float64Array.from({ length: 33 }, (_, bits) => 2 ** (FRAME_BITS - bits));
function isqrt(n) {
  let s = Math.floor(Math.sqrt(n));
  while (s * s > n) s--;
  while ((s + 1) * (s + 1) <= n) s++;
  return s;
}
function rdiv(a, b) {
  return floorDiv(2 * a + b, 2 * b);
}
function normalise(v, o) {
  const x = v[o], y = v[o + 1], z = v[o + 2];
  const bits = 32 - Math.clz32(Math.abs(x) | Math.abs(y) | Math.abs(z));
  if (bits === 0) return false;
  const scale = SCALE[bits];
  v[o] = Math.floor(x * scale);
  v[o + 1] = Math.floor(y * scale);
  v[o + 2] = Math.floor(z * scale);
  return true;
}
function cross(a, ao, b, bo, out, oo) {
  const x = a[ao + 1] * b[bo + 2] - a[ao + 2] * b[bo + 1];
  const y = a[ao + 2] * b[bo] - a[ao] * b[bo + 2];
  const z = a[ao] * b[bo + 1] - a[ao + 1] * b[bo];
  out[oo] = x;
  out[oo + 1] = y;
  out[oo + 2] = z;
}
function difference(p, u, v, out, o) {
  out[o] = p[u] - p[v];
  out[o + 1] = p[u + 1] - p[v + 1];
  out[o + 2] = p[u + 2] - p[v + 2];
}
function complete(f) {
  if (!normalise(f, 6)) return false;
  cross(f, 6, f, 0, f, 3);
  if (!normalise(f, 3)) return false;
  for (let i = 0; i < 3; i++) {
    const o = 3 * i;
    f[9 + i] = isqrt(f[o] * f[o] + f[o + 1] * f[o + 1] + f[o + 2] * f[o + 2]);
  }
  return true;
}
function frame(X, p, r, t, f) {
  difference(X, r, p, f, 0);
  difference(X, t, p, f, 3);
  if (!normalise(f, 0) || !normalise(f, 3)) return false;
  cross(f, 0, f, 3, f, 6);
  return complete(f);
}
function turnedOffsets(q2, q1, topology, turned, available) {
  const { ringStart, ring, neighbourStart, neighbours, vertexCount } = topology;
  const points = new Float64Array(3 * MAX_RING);
  const v = new Float64Array(3), c = new Float64Array(3);
  const fa = new Float64Array(12), fb = new Float64Array(12);
  for (let j = 0; j < vertexCount; j++) {
    available[j] = 0;
    const from = neighbourStart[j], k = neighbourStart[j + 1] - from;
    const rFrom = ringStart[j], rk = ringStart[j + 1] - rFrom;
    if (k === 0 || rk < 3) continue;
    for (let i = 0; i < rk; i++) {
      const u = 3 * ring[rFrom + i];
      points[3 * i] = q2[u];
      points[3 * i + 1] = q2[u + 1];
      points[3 * i + 2] = q2[u + 2];
    }
    let best = 0, pa = -1, pb = -1;
    for (let a = 0; a < 3 * rk; a += 3) {
      const ax = points[a], ay = points[a + 1], az = points[a + 2];
      for (let b = a + 3; b < 3 * rk; b += 3) {
        const d = Math.abs(points[b] - ax) + Math.abs(points[b + 1] - ay) + Math.abs(points[b + 2] - az);
        if (d > best) {
          best = d;
          pa = a;
          pb = b;
        }
      }
    }
    if (pa < 0) continue;
    difference(points, pb, pa, fa, 0);
    normalise(fa, 0);
    best = 0;
    let pc = -1;
    for (let i = 0; i < 3 * rk; i += 3) {
      if (i === pa || i === pb) continue;
      difference(points, i, pa, v, 0);
      if (!normalise(v, 0)) continue;
      cross(fa, 0, v, 0, c, 0);
      const d = Math.abs(c[0]) + Math.abs(c[1]) + Math.abs(c[2]);
      if (d > best) {
        best = d;
        pc = i;
        fa[6] = c[0];
        fa[7] = c[1];
        fa[8] = c[2];
      }
    }
    if (pc < 0) continue;
    const p = 3 * ring[rFrom + pa / 3], r = 3 * ring[rFrom + pb / 3], t = 3 * ring[rFrom + pc / 3];
    if (!complete(fa) || !frame(q1, p, r, t, fb)) continue;
    available[j] = 1;
    const o = 3 * j;
    let d0 = k * q1[o], d1 = k * q1[o + 1], d2 = k * q1[o + 2];
    for (let n = from; n < from + k; n++) {
      const u = 3 * neighbours[n];
      d0 -= q1[u];
      d1 -= q1[u + 1];
      d2 -= q1[u + 2];
    }
    turned[o] = 0;
    turned[o + 1] = 0;
    turned[o + 2] = 0;
    for (let i = 0; i < 3; i++) {
      const s = rdiv(d0 * fa[3 * i] + d1 * fa[3 * i + 1] + d2 * fa[3 * i + 2], fa[9 + i]);
      for (let a = 0; a < 3; a++) turned[o + a] += rdiv(s * fb[3 * i + a], fb[9 + i]);
    }
  }
}

// src/segment.ts
var SECTION_8 = { zero: 0, sign: 50, prefix: 155, mantissa: 2555, size: 2699, h: 1, g: 1 };
var SECTION_16 = { zero: 0, sign: 300, prefix: 825, mantissa: 15225, size: 15369, h: 6, g: 5 };
var MAX_BITS = 48;
var MAX_RESIDUAL = 2 ** 47;
var GRID_BOUND = 2 ** 30;
var EXACT_CANDIDATES = 2 ** 21;
function resolveWeights(topology, table2) {
  const weights = new Int32Array(topology.neighbours.length);
  for (let j = 0; j < topology.vertexCount; j++) {
    const from = topology.neighbourStart[j];
    if (topology.neighbourStart[j + 1] === from) continue;
    const w = table2.weights.get(topology.keys[j]);
    if (!w) throw new CorruptStreamError(`PRED has no entry for the pattern key of rank ${j}`);
    weights.set(w, from);
  }
  return weights;
}
var BITS = Uint8Array.from({ length: 16 }, (_, x) => 32 - Math.clz32(x));
var H_CLASS = Uint8Array.from({ length: 257 }, (_, x) => Math.min(32 - Math.clz32(x), 5));
var MIN2 = Uint8Array.from({ length: 257 }, (_, x) => Math.min(x, 2));
function classTable(columns, scale, cap, empty) {
  const table2 = new Uint8Array(9 * columns).fill(empty, 0, columns);
  for (let k = 1; k <= 8; k++) {
    for (let x = 0; x < columns; x++) table2[columns * k + x] = Math.min(32 - Math.clz32(Math.floor(scale * x / k)), cap);
  }
  return table2;
}
var NB = classTable(256, 4, 8, 9);
var SV = classTable(16, 2, 3, 0);
function decodeLowRank(bytes, header, topology) {
  const count = header.shapeCount + 1;
  const fields = new SegmentDecoder(
    bytes,
    {
      firstFrame: 0,
      frameCount: count,
      modes: new Uint8Array(0),
      bases: new Uint8Array(0),
      distances: new Uint8Array(0),
      stages: new Uint8Array(0),
      codedStart: header.codedStart,
      codedEnd: header.codedEnd
    },
    topology,
    0,
    new Int32Array(0),
    1,
    null,
    "SHAP"
  ).keyFields(count);
  return { header, mean: fields[0], shapes: fields.slice(1) };
}
function updateHistory(H, G, idx, v) {
  const c = v > 64 ? 64 : v < -64 ? -64 : v, h = H[idx], g = G[idx];
  H[idx] = h - (h >> 2) + 16 * Math.abs(c);
  G[idx] = g - (g >> 2) + 16 * c;
}
function checkGrid(q, j) {
  if (q > GRID_BOUND || q < -GRID_BOUND) throw new CorruptStreamError(`grid coordinate ${q} of rank ${j} beyond 2^30`);
}
var SegmentDecoder = class {
  constructor(bytes, header, topology, weightBits, weights, references, lowRank = null, what = `SEGM at frame ${header.firstFrame}`, adaptive = false) {
    /** Frames of the segment decoded so far (0 before the key frame). */
    this.decoded = 0;
    const n = 3 * topology.vertexCount;
    this.adaptive = adaptive;
    this.layout = adaptive ? SECTION_16 : SECTION_8;
    const size = this.layout.size;
    this.pIntra = probabilities(adaptive ? 0 : size);
    this.pInter = probabilities(adaptive ? 0 : size);
    this.tIntra = twoRateTable(adaptive ? size : 0);
    this.tInter = twoRateTable(adaptive ? size : 0);
    this.P = this.pIntra;
    this.two = this.tIntra;
    this.H = new Int32Array(adaptive ? n : 0);
    this.G = new Int32Array(adaptive ? n : 0);
    this.header = header;
    this.topology = topology;
    this.weightShift = 2 ** weightBits;
    this.weights = weights;
    this.rc = new RangeDecoder(bytes, header.codedStart, header.codedEnd, what);
    this.lowRank = lowRank;
    this.lowRankBase = lowRank ? new Float64Array(n) : null;
    this.history = [new Float64Array(n)];
    this.references = references;
    this.r = new Float64Array(n);
    this.rPrev = new Float64Array(n);
    this.sp = new Int8Array(n);
    this.e = new Float64Array(n);
    this.ePrev = new Float64Array(n);
    this.m = new Float64Array(n);
    const rotating = header.stages.some((stage) => stage !== STAGE_LINEAR);
    this.turned = new Float64Array(rotating ? n : 0);
    this.available = new Uint8Array(rotating ? topology.vertexCount : 0);
    this.missLin = new Float64Array(rotating ? topology.vertexCount : 0);
    this.missRot = new Float64Array(rotating ? topology.vertexCount : 0);
  }
  /** Grid coordinates by rank of the frame last decoded, `3 * rank + axis`. */
  get q() {
    return this.history[0];
  }
  /** Decodes the segment's next frame into `q`. */
  next() {
    if (this.decoded === 0) {
      this.residuals();
      this.intra();
    } else {
      this.inter(this.decoded - 1);
      const e = this.e, r = this.r;
      this.e = this.ePrev;
      this.ePrev = e;
      this.r = this.rPrev;
      this.rPrev = r;
    }
    this.decoded += 1;
  }
  /** `count` key frames in a row (17.1: SHAP's fields), each a copy. */
  keyFields(count) {
    const fields = [];
    for (let f = 0; f < count; f++) {
      this.residuals();
      this.intra();
      fields.push(this.q.slice());
    }
    return fields;
  }
  /** 17.2: the low-rank base of frame `t` into `lowRankBase`.  The sum of K products of
   * at most 2^16 x 2^30 stays below 2^50: exact in float64. */
  computeLowRankBase(t) {
    const { header, mean, shapes } = this.lowRank;
    const b = this.lowRankBase;
    const K = header.shapeCount, scale = 2 ** (header.shapeBits + header.weightBits), half = Math.floor(scale / 2);
    const w = header.weights;
    for (let idx = 0; idx < b.length; idx++) {
      let sum = 0;
      for (let k = 0; k < K; k++) sum += w[t * K + k] * shapes[k][idx];
      const value = mean[idx] + Math.floor((sum + half) / scale);
      if (value > 2 ** 31 || value < -(2 ** 31)) throw new CorruptStreamError(`frame ${t}: low-rank base ${value} beyond 2^31`);
      b[idx] = value;
    }
    return b;
  }
  /** 8.3 `residuals(INTRA, prev = 0)` into `this.r`, with the contexts of 8.2, for a key
   * frame (inter frames fuse it with their reconstruction, `inter`).  A key frame is its
   * segment's first (or a field of SHAP, which has no inter frames), so `rPrev`, `sp` and
   * the history H, G (16.3) are still zero.  The sums of the three axes are taken in one
   * pass over N(j). */
  residuals() {
    const { neighbourStart, neighbours, vertexCount } = this.topology;
    const r = this.r;
    this.P = this.pIntra;
    this.two = this.tIntra;
    for (let j = 0; j < vertexCount; j++) {
      const from = neighbourStart[j], to = neighbourStart[j + 1], k = to - from;
      let S0 = 0, S1 = 0, S2 = 0, T0 = 0, T1 = 0, T2 = 0;
      for (let i = from; i < to; i++) {
        const u = 3 * neighbours[i];
        const x = r[u], y = r[u + 1], z = r[u + 2];
        S0 += Math.abs(x);
        S1 += Math.abs(y);
        S2 += Math.abs(z);
        T0 += x;
        T1 += y;
        T2 += z;
      }
      const o = 3 * j;
      r[o] = this.contextual(o, k, S0, T0);
      r[o + 1] = this.contextual(o + 1, k, S1, T1);
      r[o + 2] = this.contextual(o + 2, k, S2, T2);
    }
  }
  /** Component `idx` (`3 * rank + axis`) of the frame's residuals: the contexts of 8.2
   * from its sums `S`, `T`, `p = prev[idx]` and `sp[idx]` (and 16.3's `h`, `g` from the
   * history), and `decode_component` (8.3, or 16.4 with RESC) with the frame's tables
   * `P`, `two`.  The zero flag needs only `m` and `h`; the other contexts are computed
   * when it is 1.  Few arguments: V8 passes each one tagged, and this runs 3 V times a
   * frame. */
  contextual(idx, k, S, T) {
    const rc = this.rc, L = this.layout, adaptive = this.adaptive, P = this.P, two = this.two;
    const p = this.rPrev[idx], Hv = adaptive ? this.H[idx] : 0, Gv = adaptive ? this.G[idx] : 0;
    const absP = Math.abs(p);
    const pb = absP < 8 ? BITS[absP] : 4;
    const m = (S < 256 ? NB[256 * k + S] : 8) * 5 + pb;
    const mh = adaptive ? m * 6 + H_CLASS[Hv >> 4] : m;
    if ((adaptive ? rc.bit2(two, L.zero + mh) : rc.bit(P, L.zero + mh)) === 0) return 0;
    const signT = sign(T), signP = sign(p), absT = Math.abs(T);
    const sv = signT * (absT < 16 ? SV[16 * k + absT] : 3);
    const pv = signP * MIN2[pb];
    const signEntry = ((sv + 3) * 5 + pv + 2) * 3 + this.sp[idx] + 1;
    const neg = adaptive ? rc.bit2(two, L.sign + signEntry * 5 + sign(Gv) * MIN2[Math.abs(Gv) >> 4] + 2) : rc.bit(P, L.sign + signEntry);
    const s = 1 - 2 * neg;
    const agree = s * sign(signT + signP) + 1;
    const prefix = L.prefix + (mh * 3 + agree) * 16;
    let n = 1;
    while ((adaptive ? rc.bit2(two, prefix + Math.min(n - 1, 15)) : rc.bit(P, prefix + Math.min(n - 1, 15))) === 1) {
      n += 1;
      if (n > MAX_BITS) throw new CorruptStreamError("residual longer than 48 bits");
    }
    let mag = 1;
    if (n >= 2) {
      const base = L.mantissa + (MIN2[pb] * 16 + Math.min(n - 2, 15)) * 3;
      const b1 = adaptive ? rc.bit2(two, base) : rc.bit(P, base);
      mag = 2 + b1;
      if (n >= 3) {
        mag = 2 * mag + (adaptive ? rc.bit2(two, base + 1 + b1) : rc.bit(P, base + 1 + b1));
        mag = mag * 2 ** (n - 3) + rc.direct(n - 3);
      }
    }
    if (mag > MAX_RESIDUAL) throw new CorruptStreamError("residual magnitude above 2^47");
    return s * mag;
  }
  /** Section 9. */
  intra() {
    const { neighbourStart, neighbours, candidateStart, vertexCount } = this.topology;
    const q = this.q, r = this.r;
    for (let j = 0; j < vertexCount; j++) {
      const cFrom = candidateStart[j], cTo = candidateStart[j + 1], nP = cTo - cFrom;
      const from = neighbourStart[j], k = neighbourStart[j + 1] - from;
      for (let axis = 0; axis < 3; axis++) {
        let pred;
        if (nP > 0) {
          pred = nP <= EXACT_CANDIDATES ? this.parallelogram(cFrom, cTo, axis) : this.parallelogramBig(cFrom, cTo, axis);
        } else if (k > 0) {
          let sum = 0;
          for (let i = from; i < from + k; i++) sum += q[3 * neighbours[i] + axis];
          pred = floorDiv(sum + Math.floor(k / 2), k);
        } else {
          pred = j > 0 ? q[3 * (j - 1) + axis] : 0;
        }
        const value = pred + r[3 * j + axis];
        checkGrid(value, j);
        q[3 * j + axis] = value;
      }
    }
  }
  parallelogram(cFrom, cTo, axis) {
    const q = this.q, c = this.topology.candidates;
    let sum = 0;
    for (let i = cFrom; i < cTo; i++) sum += q[3 * c[3 * i] + axis] + q[3 * c[3 * i + 1] + axis] - q[3 * c[3 * i + 2] + axis];
    const nP = cTo - cFrom;
    return floorDiv(sum + Math.floor(nP / 2), nP);
  }
  /** The same with BigInt, for more candidates than float64 sums hold exactly. */
  parallelogramBig(cFrom, cTo, axis) {
    const q = this.q, c = this.topology.candidates;
    let sum = 0n;
    for (let i = cFrom; i < cTo; i++) sum += BigInt(q[3 * c[3 * i] + axis] + q[3 * c[3 * i + 1] + axis] - q[3 * c[3 * i + 2] + axis]);
    const nP = BigInt(cTo - cFrom);
    const t = sum + nP / 2n;
    let quotient = t / nP;
    if (t % nP !== 0n && t < 0n) quotient -= 1n;
    return Number(quotient);
  }
  /** An inter frame: its residuals (section 8, kind INTER, prev = the previous frame's)
   * and section 10 from the base of section 14.3 (the previous frame without TOOL), for
   * the inter frame with index `i` in the header's mode lists.  One pass over the ranks:
   * rank j's residuals need only earlier ranks' residuals, and its reconstruction only
   * its own residual and earlier ranks' motion and errors, so each neighbour list is
   * read once for the contexts of 8.2 and the sums of section 10 together (the bits are
   * read in the same rank order as by `residuals`). */
  inter(i) {
    const { neighbourStart, neighbours, vertexCount } = this.topology;
    const weights = this.weights;
    const mode = this.header.modes[i], kind = this.header.bases[i], stage = this.header.stages[i];
    const history = this.history;
    const turned = this.turned, available = this.available, missLin = this.missLin, missRot = this.missRot;
    if (stage !== STAGE_LINEAR) turnedOffsets(history[1], history[0], this.topology, turned, available);
    const base = kind === BASE_LOW_RANK ? this.computeLowRankBase(this.header.firstFrame + i + 1) : history[this.header.distances[i] - 1];
    const older = kind === BASE_EXTRAPOLATION ? history[1] : null;
    const q = history.length === this.references ? history.pop() : new Float64Array(3 * vertexCount);
    history.unshift(q);
    const e = this.e, ePrev = this.ePrev, m = this.m, r = this.r, sp = this.sp;
    this.P = this.pInter;
    this.two = this.tInter;
    const H = this.H, G = this.G, adaptive = this.adaptive;
    const shift = this.weightShift, half = shift / 2;
    for (let j = 0; j < vertexCount; j++) {
      const from = neighbourStart[j], to = neighbourStart[j + 1], k = to - from;
      let S0 = 0, S1 = 0, S2 = 0, T0 = 0, T1 = 0, T2 = 0;
      let w0 = 0, w1 = 0, w2 = 0;
      let c0 = 0, c1 = 0, c2 = 0, lin = 0, rot = 0;
      if (stage !== STAGE_LINEAR) {
        for (let n = from; n < to; n++) {
          const u = neighbours[n];
          c0 += q[3 * u];
          c1 += q[3 * u + 1];
          c2 += q[3 * u + 2];
          lin += missLin[u];
          rot += missRot[u];
        }
      }
      for (let n = from; n < to; n++) {
        const u = 3 * neighbours[n], w = weights[n];
        const x = r[u], y = r[u + 1], z = r[u + 2];
        S0 += Math.abs(x);
        S1 += Math.abs(y);
        S2 += Math.abs(z);
        T0 += x;
        T1 += y;
        T2 += z;
        w0 += w * m[u];
        w1 += w * m[u + 1];
        w2 += w * m[u + 2];
      }
      const o = 3 * j;
      r[o] = this.contextual(o, k, S0, T0);
      r[o + 1] = this.contextual(o + 1, k, S1, T1);
      r[o + 2] = this.contextual(o + 2, k, S2, T2);
      sp[o] = sign(T0);
      sp[o + 1] = sign(T1);
      sp[o + 2] = sign(T2);
      if (adaptive) {
        updateHistory(H, G, o, r[o]);
        updateHistory(H, G, o + 1, r[o + 1]);
        updateHistory(H, G, o + 2, r[o + 2]);
      }
      const l0 = Math.floor((w0 + half) / shift), l1 = Math.floor((w1 + half) / shift), l2 = Math.floor((w2 + half) / shift);
      let mhat0 = l0, mhat1 = l1, mhat2 = l2, r0 = 0, r1 = 0, r2 = 0;
      const rotates = stage !== STAGE_LINEAR && available[j] === 1;
      if (rotates) {
        const round = Math.floor(k / 2);
        r0 = floorDiv(c0 + turned[o] + round, k) - base[o];
        r1 = floorDiv(c1 + turned[o + 1] + round, k) - base[o + 1];
        r2 = floorDiv(c2 + turned[o + 2] + round, k) - base[o + 2];
        if (stage === STAGE_ROTATION || rot < lin) {
          mhat0 = r0;
          mhat1 = r1;
          mhat2 = r2;
        }
      }
      let h0 = 0, h1 = 0, h2 = 0;
      if (mode === 1) {
        h0 = ePrev[o];
        h1 = ePrev[o + 1];
        h2 = ePrev[o + 2];
      } else if (mode === 2 && k > 0) {
        let e0 = 0, e1 = 0, e2 = 0;
        for (let n = from; n < to; n++) {
          const u = 3 * neighbours[n];
          e0 += e[u];
          e1 += e[u + 1];
          e2 += e[u + 2];
        }
        const round = Math.floor(k / 2);
        h0 = floorDiv(e0 + round, k);
        h1 = floorDiv(e1 + round, k);
        h2 = floorDiv(e2 + round, k);
      }
      this.reconstruct(q, base, older, o, h0, mhat0, j);
      this.reconstruct(q, base, older, o + 1, h1, mhat1, j);
      this.reconstruct(q, base, older, o + 2, h2, mhat2, j);
      if (stage === STAGE_ADAPTIVE) {
        missLin[j] = Math.abs(m[o] - l0) + Math.abs(m[o + 1] - l1) + Math.abs(m[o + 2] - l2);
        missRot[j] = rotates ? Math.abs(m[o] - r0) + Math.abs(m[o + 1] - r1) + Math.abs(m[o + 2] - r2) : missLin[j];
      }
    }
  }
  /** `e = ehat + r; m = mhat + e; q_t = base + m` for one component, the base being
   * the reference frame or the extrapolation `2 base - older` (section 14.3). */
  reconstruct(q, base, older, idx, ehat, mhat, j) {
    const e = ehat + this.r[idx];
    this.e[idx] = e;
    const motion = mhat + e;
    this.m[idx] = motion;
    const value = (older ? 2 * base[idx] - older[idx] : base[idx]) + motion;
    checkGrid(value, j);
    q[idx] = value;
  }
};

// src/decoder.ts
var EXPANSION = 4096;
function checkLimits(header, streamLength, conn, segments) {
  const { vertexCount: V, faceCount: F, frameCount: T, segmentStarts } = header;
  if (F > EXPANSION * (conn.end - conn.start + 64)) throw new LimitExceededError(`${F} faces: more than 4096 x (CONN length + 64)`);
  if (V * T > EXPANSION * streamLength) throw new LimitExceededError(`${V} x ${T} vertex-frames: more than 4096 x the stream length`);
  segments.forEach((chunk, s) => {
    const frames = (segmentStarts[s + 1] ?? T) - segmentStarts[s];
    if (V * frames > EXPANSION * (chunk.end - chunk.start + 64)) {
      throw new LimitExceededError(`segment ${s}: ${V} x ${frames} vertex-frames, more than 4096 x (SEGM length + 64)`);
    }
  });
}
var StreamDecoder = class {
  constructor(bytes) {
    this.segment = null;
    this.segmentIndex = -1;
    const container = parseContainer(bytes);
    const header = parseHead(bytes, container.head, container.major, container.minor);
    header.segmentStarts = parseFidx(bytes, container.fidx, header.frameCount);
    if (container.segments.length !== header.segmentStarts.length) {
      throw new CorruptStreamError(`${container.segments.length} SEGM chunks, FIDX lists ${header.segmentStarts.length} segments`);
    }
    checkLimits(header, bytes.length, container.conn, container.segments);
    uniformTimes(header);
    const conn = decodeConnectivity(bytes, container.conn.start, container.conn.end, header.vertexCount, header.faceCount);
    this.bytes = bytes;
    this.header = header;
    this.faces = conn.faces;
    this.order = conn.order;
    this.topology = deriveTopology(conn.faces, conn.order);
    this.weightTable = parsePred(bytes, container.pred, header.vertexCount);
    const hasInterFrames = header.frameCount > header.segmentStarts.length;
    this.weights = hasInterFrames ? resolveWeights(this.topology, this.weightTable) : new Int32Array(0);
    this.meta = container.meta ? parseMeta(bytes, container.meta, header.vertexCount, header.faceCount) : null;
    this.references = container.tool ? parseTool(bytes, container.tool) : null;
    this.rotation = container.rotn !== null;
    if (container.rotn && (this.references === null || container.rotn.end !== container.rotn.start)) {
      throw new CorruptStreamError("ROTN needs a TOOL chunk and an empty payload (section 15.1)");
    }
    if (container.resc) parseResc(container.resc);
    this.adaptiveCoding = container.resc !== null;
    this.lowRank = null;
    if (container.shap) {
      const shapes = parseShapeHeader(bytes, container.shap, header.frameCount);
      const fields = header.vertexCount * (shapes.shapeCount + 1);
      if (fields > EXPANSION * (container.shap.end - container.shap.start + 64)) {
        throw new LimitExceededError(`SHAP: ${fields} vertex-fields, more than 4096 x (SHAP length + 64)`);
      }
      this.lowRank = decodeLowRank(bytes, shapes, this.topology);
    }
    this.segmentChunks = container.segments;
  }
  get vertexCount() {
    return this.header.vertexCount;
  }
  get faceCount() {
    return this.header.faceCount;
  }
  get frameCount() {
    return this.header.frameCount;
  }
  get times() {
    return this.header.times;
  }
  get fps() {
    return this.header.fps;
  }
  /** The segment holding frame `t`: the one with the largest first frame `<= t`. */
  segmentOf(t) {
    const starts = this.header.segmentStarts;
    let lo = 0, hi = starts.length - 1;
    while (lo < hi) {
      const mid = lo + hi + 1 >>> 1;
      if (starts[mid] <= t) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }
  /** Positions of frame `t` (float32, `3 * index + axis`), into `out` if given. */
  frame(t, out) {
    const q = this.seek(t);
    const target = out ?? new Float32Array(3 * this.vertexCount);
    const { origin, step } = this.header;
    const order = this.order;
    for (let j = 0; j < order.length; j++) {
      const o = 3 * order[j];
      target[o] = origin[0] + q[3 * j] * step;
      target[o + 1] = origin[1] + q[3 * j + 1] * step;
      target[o + 2] = origin[2] + q[3 * j + 2] * step;
    }
    return target;
  }
  /** Integer grid coordinates `q` of frame `t` (`3 * index + axis`), into `out` if given. */
  grid(t, out) {
    const q = this.seek(t);
    const target = out ?? new Int32Array(3 * this.vertexCount);
    const order = this.order;
    for (let j = 0; j < order.length; j++) {
      const o = 3 * order[j];
      target[o] = q[3 * j];
      target[o + 1] = q[3 * j + 1];
      target[o + 2] = q[3 * j + 2];
    }
    return target;
  }
  /** Frames `start ..` in order, each with fresh positions. */
  *frames(start = 0) {
    for (let t = start; t < this.frameCount; t++) yield { index: t, time: this.header.times[t], positions: this.frame(t) };
  }
  /** Grid coordinates by rank of frame `t`, decoding forward from the current frame
   * when `t` is ahead of it in the same segment, else from `t`'s segment start. */
  seek(t) {
    if (!Number.isInteger(t) || t < 0 || t >= this.frameCount) throw new RangeError(`frame ${t} outside 0 .. ${this.frameCount - 1}`);
    const s = this.segmentOf(t);
    const first = this.header.segmentStarts[s];
    if (!this.segment || this.segmentIndex !== s || first + this.segment.decoded - 1 > t) {
      this.segment = null;
      const frames = (this.header.segmentStarts[s + 1] ?? this.frameCount) - first;
      const header = parseSegmentHeader(
        this.bytes,
        this.segmentChunks[s],
        first,
        frames,
        s,
        this.references,
        this.lowRank !== null,
        this.rotation
      );
      this.segment = new SegmentDecoder(
        this.bytes,
        header,
        this.topology,
        this.weightTable.weightBits,
        this.weights,
        this.references ?? 1,
        this.lowRank,
        void 0,
        this.adaptiveCoding
      );
      this.segmentIndex = s;
    }
    const segment = this.segment;
    try {
      while (first + segment.decoded - 1 < t) segment.next();
    } catch (error) {
      this.segment = null;
      throw error;
    }
    return segment.q;
  }
};
function openStream(bytes) {
  return new StreamDecoder(bytes);
}
function decode(bytes, options = {}) {
  const stream = new StreamDecoder(bytes);
  const { vertexCount: V, frameCount: T } = stream;
  const positions = new Float32Array(T * V * 3);
  const grid = options.grid ? new Int32Array(T * V * 3) : void 0;
  for (let t = 0; t < T; t++) {
    stream.frame(t, positions.subarray(3 * V * t, 3 * V * (t + 1)));
    if (grid) stream.grid(t, grid.subarray(3 * V * t, 3 * V * (t + 1)));
  }
  const { header, faces, meta } = stream;
  return { header, positions, faces, times: header.times, fps: header.fps, meta, ...grid ? { grid } : {} };
}
export {
  ByteReader,
  CorruptStreamError,
  LimitExceededError,
  MeshseqError,
  NotAStreamError,
  RangeDecoder,
  StreamDecoder,
  UnsupportedError,
  crc32,
  decode,
  openStream,
  parseContainer,
  probabilities
};
