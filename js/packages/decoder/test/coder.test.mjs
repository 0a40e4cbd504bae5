// Unit tests of CRC-32, the varints, the range decoder and the container against
// bytes worked out by hand from spec/meshseq.md (sections 1, 2 and 7).
import assert from "node:assert/strict";
import { test } from "node:test";
import {
  ByteReader, CorruptStreamError, crc32, LimitExceededError, MeshseqError, NotAStreamError,
  parseContainer, probabilities, RangeDecoder, UnsupportedError,
} from "../dist/index.mjs";
import { container, RangeEncoder } from "./streams.mjs";

const bytes = (...xs) => Uint8Array.from(xs);
const ascii = (s) => Uint8Array.from(s, (c) => c.charCodeAt(0));

// ------------------------------------------------------------------ CRC-32

test("CRC-32: the catalogue check value and one-byte values", () => {
  // CRC-32/ISO-HDLC check value: CRC of the ASCII "123456789" is 0xCBF43926.
  assert.equal(crc32(ascii("123456789")), 0xcbf43926);
  assert.equal(crc32(new Uint8Array(0)), 0);
  // One byte 0x00: the register 0xFFFFFFFF after 8 reflected shifts of the polynomial
  // gives table[0xFF] = 0x2D02EF8D, xor 0x00FFFFFF -> 0xD202EF8D (a well-known value).
  assert.equal(crc32(bytes(0x00)), 0xd202ef8d);
  // A sub-range is the CRC of those bytes alone.
  assert.equal(crc32(ascii("xx123456789yy"), 2, 11), 0xcbf43926);
});

// ------------------------------------------------------------------ varints

const reader = (...xs) => new ByteReader(bytes(...xs), 0, xs.length, "test");

test("varuint: LEB128, least significant group first", () => {
  assert.equal(reader(0x00).varuint(), 0);
  assert.equal(reader(0x7f).varuint(), 127);
  assert.equal(reader(0x80, 0x01).varuint(), 128);
  // 624485 = 0b100110_0001110_1100101: groups 0x65, 0x0E, 0x26 -> E5 8E 26.
  assert.equal(reader(0xe5, 0x8e, 0x26).varuint(), 624485);
  // 2^26 = group 0x20 at position 3 (7 * 3 = 21; 2^26 = 2^5 * 2^21): 80 80 80 20.
  assert.equal(reader(0x80, 0x80, 0x80, 0x20).varuint(), 2 ** 26);
  // 2^53 + 1 needs 8 groups (56 bits); it is read without wrapping and stays above 2^53.
  const r = reader(0x81, 0x80, 0x80, 0x80, 0x80, 0x80, 0x80, 0x10);
  assert.ok(r.varuint() >= 2 ** 53);
  // Ten bytes is the longest: nine 0xFF then 0x7F is 2^70 - 1 (rounded; far above 2^53).
  assert.ok(reader(...Array(9).fill(0xff), 0x7f).varuint() > 2 ** 69);
  assert.throws(() => reader(...Array(10).fill(0xff), 0x01).varuint(), CorruptStreamError);
  assert.throws(() => reader(0x80).varuint(), CorruptStreamError); // ends inside the varint
});

test("svarint: zig-zag", () => {
  // z = 0, 1, 2, 3, 4 -> 0, -1, 1, -2, 2; z = 65533 (0xFD 0xFF 0x03) -> -32767.
  assert.deepEqual([0, 1, 2, 3, 4].map((z) => reader(z).svarint()), [0, -1, 1, -2, 2]);
  assert.equal(reader(0xfd, 0xff, 0x03).svarint(), -32767);
  assert.equal(reader(0xfe, 0xff, 0x03).svarint(), 32767);
});

test("fixed-size fields are little-endian; reading past the end is corrupt", () => {
  const r = reader(0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0, 0, 0, 0, 0, 0, 0xf0, 0x3f);
  assert.equal(r.u16(), 0x0201);
  assert.equal(r.u16(), 0x0403);
  assert.equal(r.u32(), 0x08070605);
  assert.equal(r.f64(), 1.0); // 0x3FF0000000000000
  assert.throws(() => r.u8(), CorruptStreamError);
  // u64 with the high word set: 2^32 * 1 + 5.
  assert.equal(reader(5, 0, 0, 0, 1, 0, 0, 0).u64(), 2 ** 32 + 5);
});

// ------------------------------------------------------------------ range decoder

test("range decoder: decisions with p = 2048 from code 0 and code 0xFFFFFFFF", () => {
  // init: range = 0xFFFFFFFF, code = 0.  bound = (0xFFFFFFFF >> 12) * 2048
  //   = 0xFFFFF * 2048 = 0x7FFFF800; code < bound: bit 0, range = 0x7FFFF800,
  //   p = 2048 + (2048 >> 5) = 2112.  Next: bound = (0x7FFFF800 >> 12) * 2112
  //   = 0x7FFFF * 2112 = 1107294144 > 0: bit 0, p = 2112 + (1984 >> 5) = 2174.
  let probs = probabilities(1);
  let rc = new RangeDecoder(bytes(0, 0, 0, 0), 0, 4, "test");
  assert.equal(rc.bit(probs, 0), 0);
  assert.equal(probs[0], 2112);
  assert.equal(rc.bit(probs, 0), 0);
  assert.equal(probs[0], 2174);
  // code = 0xFFFFFFFF >= bound 0x7FFFF800: bit 1, p = 2048 - 64 = 1984.  (A signed
  // `range >> 12` would make bound negative here.)  range = code = 0x800007FF; then
  // bound = 0x80000 * 1984 = 0x3E000000 <= code: bit 1 again, p = 1984 - 62 = 1922.
  probs = probabilities(1);
  rc = new RangeDecoder(bytes(0xff, 0xff, 0xff, 0xff), 0, 4, "test");
  assert.equal(rc.bit(probs, 0), 1);
  assert.equal(probs[0], 1984);
  assert.equal(rc.bit(probs, 0), 1);
  assert.equal(probs[0], 1922);
});

test("range decoder: direct bits", () => {
  // code 0x80000000: range >> 1 = 0x7FFFFFFF <= code: 1, code = 1; then range
  // 0x3FFFFFFF > 1: 0.  direct(2) = 0b10.
  assert.equal(new RangeDecoder(bytes(0x80, 0, 0, 0), 0, 4, "t").direct(2), 2);
  // code 0x7FFFFFFF equals range >> 1 = 0x7FFFFFFF: the bit is 1 (code >= range),
  // although code's top bit is 0.
  assert.equal(new RangeDecoder(bytes(0x7f, 0xff, 0xff, 0xff), 0, 4, "t").direct(1), 1);
  // Code 0xFFFFFFFF: after i halvings range = 2^(32-i) - 1 and code = 2^(32-i) + i - 1,
  // so the first 8 bits are all 1.  Then range 2^24 - 1 < 2^24 normalises:
  // range = 2^32 - 256, code = ((2^24 + 7) << 8 | 0x12) mod 2^32 = 0x712.
  const rc = new RangeDecoder(bytes(0xff, 0xff, 0xff, 0xff, 0x12), 0, 5, "t");
  assert.equal(rc.direct(8), 255);
  // Seven more halvings: range 0x7FFFFF80 .. 0x1FFFFFE, all above code 0x712: seven 0s,
  // no normalisation.  The eighth halving leaves 0xFFFFFF < 2^24, whose normalisation
  // needs a sixth byte: corrupt.
  assert.equal(rc.direct(7), 0);
  assert.throws(() => rc.direct(1), CorruptStreamError);
});

test("range decoder: a byte needed past the end is corrupt, also in the final normalise", () => {
  assert.throws(() => new RangeDecoder(bytes(0, 0, 0), 0, 3, "t"), CorruptStreamError);
  // direct(8) from 4 bytes ends with range < 2^24, whose normalisation needs a fifth byte.
  assert.throws(() => new RangeDecoder(bytes(0, 0, 0, 0), 0, 4, "t").direct(8), CorruptStreamError);
  assert.equal(new RangeDecoder(bytes(0, 0, 0, 0), 0, 4, "t").direct(7), 0);
});

test("range decoder: direct(45) round-trips values past 2^32 exactly", () => {
  const values = [0, 1, 2 ** 45 - 1, 2 ** 44 + 12345, 2 ** 32 + 1, 35184372088831];
  const enc = new RangeEncoder();
  for (const v of values) enc.direct(v, 45);
  const data = enc.finish();
  const rc = new RangeDecoder(data, 0, data.length, "t");
  assert.deepEqual(values.map(() => rc.direct(45)), values);
});

// ------------------------------------------------------------------ container

const REQUIRED_SET = ["HEAD", "CONN", "PRED", "FIDX"].map((type, i) => ({ type, payload: bytes(i + 1, i + 2) }));

test("container: a well-formed table gives each chunk's payload range", () => {
  const data = container([...REQUIRED_SET, { type: "SEGM", payload: bytes(9, 9, 9) }]);
  // 8 magic + 8 version/flags/count + 5 * 28 table + 4 CRC = 160: HEAD at 160 .. 162.
  const c = parseContainer(data);
  assert.deepEqual([c.head.start, c.head.end, c.conn.start, c.fidx.end], [160, 162, 162, 168]);
  assert.deepEqual(c.segments.map((s) => [s.start, s.end]), [[168, 171]]);
  assert.equal(c.meta, null);
  assert.deepEqual([data[8], data[9]], [1, 0]);
});

test("container: an unknown optional chunk is skipped, an unknown required one refused", () => {
  const extra = (flags) => container([...REQUIRED_SET, { type: "XTRA", flags, payload: bytes(7) }], { minor: 3 });
  assert.equal(parseContainer(extra(0)).minor, 3);
  assert.throws(() => parseContainer(extra(1)), UnsupportedError);
});

test("container: refusals and their kinds", () => {
  const good = container(REQUIRED_SET);
  const kind = (data) => {
    try { parseContainer(data); } catch (e) { assert.ok(e instanceof MeshseqError); return e.kind; }
    return "accepted";
  };
  assert.equal(kind(new Uint8Array(0)), "not-a-stream");
  assert.equal(kind(good.slice(0, 5)), "corrupt"); // ends inside the magic
  assert.equal(kind(Uint8Array.of(0x89, 0x4e)), "not-a-stream");
  assert.throws(() => parseContainer(Uint8Array.of(0x88)), NotAStreamError);
  assert.equal(kind(container(REQUIRED_SET, { major: 2 })), "unsupported");
  assert.equal(kind(container([], { count: 0 })), "corrupt");
  assert.throws(() => parseContainer(container([], { count: 2 ** 20 + 1 })), LimitExceededError);
  assert.equal(kind(Uint8Array.from([...good, 0])), "corrupt"); // a byte after the last payload
  assert.equal(kind(good.slice(0, good.length - 1)), "corrupt"); // cut in the last payload
  const badTableCrc = good.slice(); badTableCrc[20] ^= 1; // inside the first table entry
  assert.equal(kind(badTableCrc), "corrupt");
  const badPayload = good.slice(); badPayload[good.length - 1] ^= 1;
  assert.equal(kind(badPayload), "corrupt");
  // An offset moved by one (table CRC recomputed): payloads must follow each other.
  assert.equal(kind(container(REQUIRED_SET, { tweak: (t) => { t[16 + 28 + 8] += 1; return t; } })), "corrupt");
  assert.equal(kind(container(REQUIRED_SET.slice(1))), "corrupt"); // no HEAD
  assert.equal(kind(container([...REQUIRED_SET, REQUIRED_SET[0]])), "corrupt"); // two HEADs
  const meta = { type: "META", flags: 0, payload: bytes(0x7b, 0x7d) };
  assert.equal(kind(container([...REQUIRED_SET, meta, meta])), "corrupt"); // two METAs
  assert.equal(kind(container([...REQUIRED_SET.reverse(), meta])), "accepted"); // any order
});
