// Decoding in a Web Worker: `new MSQPlugin(parser, {decode: workerDecoder({decoderURL})})`.

/**
 * A `decode(bytes) -> Promise` function that runs `@meshseq/decoder`'s `decode` in one
 * module worker (created on first use, shared by every call).  `decoderURL` is the URL
 * of the decoder's ESM file (workers do not see the page's import map).  A decoder
 * error is re-thrown with the decoder's name, kind and message.
 * @param {{decoderURL: string | URL, workerURL?: string | URL}} options
 */
export function workerDecoder({ decoderURL, workerURL = new URL("./decode-worker.js", import.meta.url) }) {
  let worker = null;
  let nextId = 0;
  const pending = new Map();
  const start = () => {
    worker = new Worker(workerURL, { type: "module" });
    worker.postMessage({ decoderURL: String(new URL(decoderURL, location.href)) });
    worker.onmessage = ({ data }) => {
      const { resolve, reject } = pending.get(data.id);
      pending.delete(data.id);
      if (data.error) reject(Object.assign(new Error(data.error.message), { name: data.error.name, kind: data.error.kind }));
      else resolve(data.decoded);
    };
    worker.onerror = (event) => {
      for (const { reject } of pending.values()) reject(new Error(`meshseq decode worker: ${event.message}`));
      pending.clear();
    };
  };
  return (bytes) => {
    if (worker === null) start();
    const id = nextId++;
    return new Promise((resolve, reject) => {
      pending.set(id, { resolve, reject });
      worker.postMessage({ id, bytes });
    });
  };
}
