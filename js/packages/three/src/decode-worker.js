// Module worker that decodes meshseq streams off the main thread (see workerDecoder in
// worker.js).  Module workers do not see the page's import map, so the first message
// names the decoder module's URL; every later message is {id, bytes} and is answered
// with {id, decoded} (its arrays transferred) or {id, error: {name, kind, message}}.
let decoder = null;

self.onmessage = async ({ data }) => {
  if (data.decoderURL) {
    decoder = import(data.decoderURL);
    return;
  }
  const { id, bytes } = data;
  try {
    const decoded = (await decoder).decode(bytes);
    const transfer = [...new Set([decoded.positions.buffer, decoded.faces.buffer, decoded.times.buffer])];
    self.postMessage({ id, decoded }, transfer);
  } catch (error) {
    self.postMessage({ id, error: { name: error.name, kind: error.kind, message: error.message } });
  }
};
