// @meshseq/decoder: a decoder of meshseq 1.0 streams, written from spec/meshseq.md.
export { decode, openStream, StreamDecoder } from "./decoder.js";
export type { Decoded, DecodeOptions } from "./decoder.js";
export type { Header, Meta, Submesh } from "./chunks.js";
export { MeshseqError, NotAStreamError, UnsupportedError, CorruptStreamError, LimitExceededError } from "./errors.js";
export type { ErrorKind } from "./errors.js";
// Low-level pieces, for tests and tools that work on the container or the coder.
export { parseContainer } from "./container.js";
export type { Chunk, Container } from "./container.js";
export { ByteReader } from "./bytes.js";
export { RangeDecoder, probabilities } from "./rangecoder.js";
export { crc32 } from "./crc32.js";
