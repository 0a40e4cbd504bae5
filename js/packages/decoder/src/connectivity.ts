// The connectivity payload of spec section 5: valence-coded traversal, permutation,
// fallback faces and the face-order block.

import { CorruptStreamError, LimitExceededError } from "./errors.js";
import { bitLength } from "./exact.js";
import { probabilities, RangeDecoder } from "./rangecoder.js";

const KEEP_FACE_ORDER = 0x01;
const PERMUTATION_DELTA = 0x02;
const FACE_ORDER_DELTA = 0x04;
const KNOWN_FLAGS = KEEP_FACE_ORDER | PERMUTATION_DELTA | FACE_ORDER_DELTA;
const EG_MAX_PREFIX = 40;

export interface Connectivity {
  /** `F` faces in vertex index numbering, in output order (5.7), `a, b, c` each. */
  faces: Uint32Array;
  /** `order[rank]` is the index of the vertex of that rank (5.5). */
  order: Int32Array;
}

/** An active list (5.3): its head slot and its length. */
interface List {
  head: number;
  length: number;
}

function corrupt(message: string): never {
  throw new CorruptStreamError(`CONN: ${message}`);
}

/** The symbol codes of 5.2 over one payload's fresh probability tables. */
class Symbols {
  readonly rc: RangeDecoder;
  readonly component = probabilities(1);
  readonly op = probabilities(6);
  readonly valence = probabilities(48);
  readonly valenceTail = probabilities(32);
  readonly dummy = probabilities(32);
  readonly offset = probabilities(32);
  readonly depth = probabilities(32);
  readonly freeA = probabilities(32);
  readonly vdMag = probabilities(32);
  readonly vdSign = probabilities(1);
  readonly fdMag = probabilities(32);
  readonly fdSign = probabilities(1);
  readonly rot = probabilities(2);
  private valenceContext = 1;

  constructor(rc: RangeDecoder) {
    this.rc = rc;
  }

  /** `EG(T)`: up to 40 prefix decisions, so at most 2^41 - 2. */
  expGolomb(table: Uint16Array): number {
    let n = 0;
    while (this.rc.bit(table, Math.min(n, 31)) === 1) {
      n += 1;
      if (n > EG_MAX_PREFIX) corrupt("exp-Golomb prefix longer than 40");
    }
    return 2 ** n - 1 + this.rc.direct(n);
  }

  signed(mag: Uint16Array, signTable: Uint16Array): number {
    const m = this.expGolomb(mag);
    return m > 0 && this.rc.bit(signTable, 0) === 1 ? -m : m;
  }

  nextValence(): number {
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
  operation(ctx: number): number {
    if (this.rc.bit(this.op, 3 * ctx) === 0) return 0;
    if (this.rc.bit(this.op, 3 * ctx + 1) === 0) return 1;
    if (this.rc.bit(this.op, 3 * ctx + 2) === 0) return 2;
    return 3;
  }

  rotation(): number {
    return this.rc.bit(this.rot, 0) === 0 ? 0 : 1 + this.rc.bit(this.rot, 1);
  }
}

/** The traversal state of 5.3 and the procedures of 5.3.1 and 5.4. */
class Traversal {
  private readonly sym: Symbols;
  private readonly vertexCount: number;
  private readonly faceCap: number;
  private readonly budget: number;
  private walked = 0;
  // Slots, in growable parallel arrays.  `free` is float64: a valence read through
  // the exp-Golomb tail reaches 2^41.
  private slotCount = 0;
  private vert = new Int32Array(64);
  private prv = new Int32Array(64);
  private nxt = new Int32Array(64);
  private free = new Float64Array(64);
  private alive = new Uint8Array(64);
  /** Emitted triangles as vertex ids, three entries each. */
  emitted = new Int32Array(192);
  emittedCount = 0;
  /** `refs[r]` of each real vertex. */
  readonly refs: Int32Array;
  realCount = 0;
  private dummyCount = 0;
  private current: List = { head: 0, length: 0 };
  private readonly stack: List[] = [];
  private readonly faceCount: number;

  constructor(sym: Symbols, vertexCount: number, faceCount: number) {
    this.sym = sym;
    this.vertexCount = vertexCount;
    this.faceCount = faceCount;
    this.faceCap = 4 * faceCount;
    this.budget = 8 * (vertexCount + faceCount) + 65536;
    this.refs = new Int32Array(vertexCount);
  }

  private newSlot(vert: number, free: number): number {
    if (this.slotCount === this.vert.length) {
      const grow = <T extends Int32Array | Float64Array | Uint8Array>(a: T): T => {
        const b = new (a.constructor as new (n: number) => T)(a.length * 2);
        b.set(a);
        return b;
      };
      this.vert = grow(this.vert); this.prv = grow(this.prv); this.nxt = grow(this.nxt);
      this.free = grow(this.free); this.alive = grow(this.alive);
    }
    const s = this.slotCount++;
    this.vert[s] = vert;
    this.free[s] = free;
    this.alive[s] = 1;
    return s;
  }

  private appendFace(a: number, b: number, c: number): void {
    if (this.emittedCount + 3 > this.emitted.length) {
      const grown = new Int32Array(this.emitted.length * 2);
      grown.set(this.emitted);
      this.emitted = grown;
    }
    this.emitted[this.emittedCount++] = a;
    this.emitted[this.emittedCount++] = b;
    this.emitted[this.emittedCount++] = c;
  }

  get faceTotal(): number {
    return this.emittedCount / 3;
  }

  private use(s: number): void {
    this.free[s] -= 1;
    if (this.free[s] < 0) corrupt("a vertex uses more edges than its valence");
  }

  private emit(a: number, b: number, c: number): void {
    const va = this.vert[a], vb = this.vert[b], vc = this.vert[c];
    if (va === vb || vb === vc || va === vc) corrupt("a face with a repeated vertex");
    this.appendFace(va, vb, vc);
  }

  private newReal(ref: number): number {
    if (this.realCount === this.vertexCount) corrupt("more vertices than HEAD's n_vertices");
    const r = this.realCount++;
    this.refs[r] = ref;
    return r;
  }

  private walk(start: number, offset: number, n: number): number {
    const back = n - offset;
    this.walked += Math.min(offset, back);
    if (this.walked > this.budget) throw new LimitExceededError("CONN: traversal exceeds its walk budget");
    let s = start;
    if (offset <= back) for (let i = 0; i < offset; i++) s = this.nxt[s];
    else for (let i = 0; i < back; i++) s = this.prv[s];
    return s;
  }

  private closeList(candidates: number[], list: List): void {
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

  private close(candidates: number[]): void {
    this.closeList(candidates, this.current);
    while (this.current.length === 0 && this.stack.length > 0) this.current = this.stack.pop() as List;
  }

  /** JOIN: the face from the focus to slot `s`; returns slot B (slot A is `s`). */
  private join(s: number, freeA: number): number {
    const f = this.current.head, p = this.prv[f];
    if (!(freeA >= 0 && freeA <= this.free[s] - 2)) corrupt("free_a out of range");
    this.emit(f, p, s);
    const b = this.newSlot(this.vert[s], this.free[s] - 2 - freeA);
    this.free[s] = freeA;
    const nb = this.nxt[s];
    this.nxt[s] = f; this.prv[f] = s;
    this.prv[b] = p; this.nxt[b] = nb; this.nxt[p] = b; this.prv[nb] = b;
    this.use(f);
    this.use(p);
    return b;
  }

  private insert(x: number, valence: number): void {
    const f = this.current.head, p = this.prv[f];
    this.appendFace(this.vert[f], this.vert[p], x);
    const t = this.newSlot(x, valence - 2);
    this.prv[t] = p; this.nxt[t] = f; this.nxt[p] = t; this.prv[f] = t;
    this.current.length += 1;
    this.use(f);
    this.use(p);
    this.close([f, p, t]);
  }

  private split(offset: number, freeA: number): void {
    const n = this.current.length;
    if (!(offset >= 2 && offset <= n - 3)) corrupt("SPLIT offset out of range");
    const f = this.current.head, p = this.prv[f];
    const a = this.walk(f, offset, n);
    const b = this.join(a, freeA);
    const second: List = { head: b, length: n - offset };
    this.closeList([b, p], second);
    if (second.length > 0) this.stack.push(second);
    this.current.length = offset + 1;
    this.close([f, a]);
  }

  private merge(depth: number, offset: number, freeA: number): void {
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
  run(): void {
    const sym = this.sym, rc = sym.rc;
    while (rc.bit(sym.component, 0) === 1) {
      if (this.faceTotal >= this.faceCap) corrupt("more faces than 4 x n_faces");
      const d0 = sym.nextValence(), d1 = sym.nextValence(), d2 = sym.nextValence();
      const a = this.newReal(-1), b = this.newReal(a), c = this.newReal(a);
      const s0 = this.newSlot(a, d0 - 2), s1 = this.newSlot(b, d1 - 2), s2 = this.newSlot(c, d2 - 2);
      this.nxt[s0] = s1; this.nxt[s1] = s2; this.nxt[s2] = s0;
      this.prv[s0] = s2; this.prv[s1] = s0; this.prv[s2] = s1;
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
}

/** Rotates face `i` of `faces` in place to its lexicographically smallest rotation. */
function rotateSmallest(faces: Uint32Array, i: number): void {
  const a = faces[3 * i], b = faces[3 * i + 1], c = faces[3 * i + 2];
  const less = (x0: number, x1: number, x2: number, y0: number, y1: number, y2: number) =>
    x0 < y0 || (x0 === y0 && (x1 < y1 || (x1 === y1 && x2 < y2)));
  let r0 = a, r1 = b, r2 = c;
  if (less(b, c, a, r0, r1, r2)) { r0 = b; r1 = c; r2 = a; }
  if (less(c, a, b, r0, r1, r2)) { r0 = c; r1 = a; r2 = b; }
  faces[3 * i] = r0; faces[3 * i + 1] = r1; faces[3 * i + 2] = r2;
}

/** 5.7 steps 1 and 2: the canonical face list.  Sorting compares the three indices
 * one by one (a single key would need 78 bits). */
function canonical(faces: Uint32Array): Uint32Array {
  const count = faces.length / 3;
  for (let i = 0; i < count; i++) rotateSmallest(faces, i);
  const idx = new Uint32Array(count);
  for (let i = 0; i < count; i++) idx[i] = i;
  idx.sort((x, y) => faces[3 * x] - faces[3 * y] || faces[3 * x + 1] - faces[3 * y + 1] || faces[3 * x + 2] - faces[3 * y + 2]);
  const sorted = new Uint32Array(faces.length);
  for (let i = 0; i < count; i++) sorted.set(faces.subarray(3 * idx[i], 3 * idx[i] + 3), 3 * i);
  return sorted;
}

/** Decodes a CONN payload `bytes[start, end)` for `V` vertices and `F` faces. */
export function decodeConnectivity(bytes: Uint8Array, start: number, end: number, vertexCount: number, faceCount: number): Connectivity {
  if (end - start < 1) corrupt("empty payload");
  const flags = bytes[start];
  if (flags & ~KNOWN_FLAGS) corrupt(`reserved flag bits set (0x${flags.toString(16)})`);
  if (flags & FACE_ORDER_DELTA && !(flags & KEEP_FACE_ORDER)) corrupt("FACE_ORDER_DELTA without KEEP_FACE_ORDER");
  const sym = new Symbols(new RangeDecoder(bytes, start + 1, end, "CONN"));
  const rc = sym.rc;
  const traversal = new Traversal(sym, vertexCount, faceCount);
  traversal.run();

  // The valence-coded faces T: the emitted faces without a dummy vertex.
  const emitted = traversal.emitted;
  const valenceCoded: number[] = [];
  for (let i = 0; i < traversal.emittedCount; i += 3) {
    if (emitted[i] >= 0 && emitted[i + 1] >= 0 && emitted[i + 2] >= 0) valenceCoded.push(emitted[i], emitted[i + 1], emitted[i + 2]);
  }
  const tCount = valenceCoded.length / 3;
  if (tCount > faceCount) corrupt("more valence-coded faces than n_faces");

  // 5.5 Permutation.
  const visited = traversal.realCount;
  const wV = bitLength(vertexCount - 1);
  const used = new Uint8Array(vertexCount);
  const order = new Int32Array(vertexCount);
  const refs = traversal.refs;
  for (let r = 0; r < visited; r++) {
    let v: number;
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

  // 5.6 Fallback faces, then every face from ranks to indices.
  const faces = new Uint32Array(3 * faceCount);
  for (let i = 0; i < valenceCoded.length; i++) faces[i] = order[valenceCoded[i]];
  for (let i = valenceCoded.length; i < faces.length; i++) {
    const rank = rc.direct(wV);
    if (rank >= vertexCount) corrupt("fallback face rank out of range");
    faces[i] = order[rank];
  }

  // 5.7 Output faces.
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
    for (let e = 0; e < 3; e++) out[3 * i + e] = canon[3 * pos + ((k + e) % 3)];
    prev = pos;
  }
  return { faces: out, order };
}
