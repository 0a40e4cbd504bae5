// Play files in the example viewer inside headless Chromium (software WebGL through
// SwiftShader) and report what it shows.  Reads a JSON request from stdin:
//   {"chromium": path, "page": url of viewer.html, "items": [
//      {"url": file url, "mode": "morph" | "morph-worker" | "stream", "clip": name (optional),
//       "times": [t0, ...], "screenshots": prefix}]}
// For every item it opens the file, selects the clip and, at each time, seeks the viewer,
// renders, saves a PNG of the canvas (prefix + "-<k>.png") and reports, for every mesh in
// scene order, the vertex positions three.js plays (Mesh.getVertexPosition: morph targets
// and skinning applied, in the mesh's own space, rounded to float32 as the GPU holds
// them) as base64 float32, its matrixWorld, and the camera's view-projection matrix and
// the canvas size in pixels.  A file the viewer refuses gives {"url", "mode", "error":
// {name, kind, message}, "shown": the page's error line} instead.  Output (stdout):
//   [{"url", "mode", "state", "frames": [{"time", "screenshot", "viewProjection", "width",
//     "height", "meshes": [{"name", "count", "matrixWorld", "positions"}]}]}]
import fs from "node:fs";
import puppeteer from "puppeteer-core";

const request = JSON.parse(fs.readFileSync(0, "utf8"));
const browser = await puppeteer.launch({
  executablePath: request.chromium,
  headless: "shell",
  args: ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox", "--window-size=800,600"],
  defaultViewport: { width: 800, height: 600, deviceScaleFactor: 1 },
});
const problems = [];
try {
  const page = await browser.newPage();
  page.on("pageerror", (error) => problems.push(`page error: ${error.message}`));
  page.on("console", (message) => {
    if (message.type() === "error") problems.push(`console error: ${message.text()}`);
  });
  await page.goto(request.page, { waitUntil: "load" });
  await page.waitForFunction(() => document.body.dataset.ready === "true", { timeout: 30000 });
  const results = [];
  for (const item of request.items) {
    const state = await page.evaluate(async (url, mode, clip) => {
      try {
        await window.viewer.open(url, { mode });
      } catch (error) {
        return { error: { name: error.name, kind: error.kind ?? null, message: error.message } };
      }
      if (clip !== undefined) window.viewer.selectClip(clip);
      return window.viewer.state();
    }, item.url, item.mode, item.clip);
    if (state.error) {
      results.push({ url: item.url, mode: item.mode, error: state.error, shown: await page.$eval("#error", (e) => e.textContent) });
      continue;
    }
    const frames = [];
    for (const [k, time] of item.times.entries()) {
      const shown = await page.evaluate((seconds) => {
        const { viewer } = window;
        viewer.seek(seconds);
        const vertex = new viewer.THREE.Vector3();
        const meshes = [];
        viewer.scene.updateMatrixWorld(true);
        viewer.scene.traverse((object) => {
          if (!object.isMesh) return;
          const count = object.geometry.attributes.position.count;
          const positions = new Float32Array(3 * count);
          for (let i = 0; i < count; i++) {
            object.getVertexPosition(i, vertex);
            positions[3 * i] = vertex.x;
            positions[3 * i + 1] = vertex.y;
            positions[3 * i + 2] = vertex.z;
          }
          const bytes = new Uint8Array(positions.buffer);
          let binary = "";
          for (let i = 0; i < bytes.length; i += 0x8000) binary += String.fromCharCode(...bytes.subarray(i, i + 0x8000));
          meshes.push({ name: object.name, count, matrixWorld: object.matrixWorld.elements, positions: btoa(binary) });
        });
        const { camera } = viewer;
        const viewProjection = camera.projectionMatrix.clone().multiply(camera.matrixWorldInverse).elements;
        const canvas = document.querySelector("#view canvas");
        return { time: seconds, meshes, viewProjection, width: canvas.width, height: canvas.height, state: viewer.state() };
      }, time);
      shown.screenshot = `${item.screenshots}-${k}.png`;
      // The canvas's own pixels (preserveDrawingBuffer), read after the render finished:
      // a compositor screenshot can catch the frame before the GPU process presented it.
      const png = await page.evaluate(() => document.querySelector("#view canvas").toDataURL("image/png"));
      fs.writeFileSync(shown.screenshot, Buffer.from(png.slice(png.indexOf(",") + 1), "base64"));
      frames.push(shown);
    }
    results.push({ url: item.url, mode: item.mode, state, frames });
  }
  if (problems.length) throw new Error(problems.join("\n"));
  process.stdout.write(JSON.stringify(results));
} finally {
  await browser.close();
}
