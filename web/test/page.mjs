// The page test: serves the repository on 127.0.0.1, opens the demo in headless Chromium
// (Debian's, driven by playwright-core) with WebGPU on SwiftShader, runs the trained PyDNet on
// a bundled photo, and checks the depth canvas against the native build's colour image of the
// same photo (data/results/table_depth.png, written by `wgdepth run`); then the same for the
// bokeh toggle (data/results/table_bokeh.png), MiDaS small from a file given to the page
// (data/results/table_midas_small_1_16.png) and DSNet from a .zip of its TensorFlow checkpoint
// (data/results/table_dsnet.png). Saves a screenshot of the page.
//   node web/test/page.mjs [screenshot.png]     (after sh web/build.sh)
import { createHash } from "node:crypto";
import { createServer } from "node:http";
import { readFile } from "node:fs/promises";
import { extname, join, normalize, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const ROOT = resolve(fileURLToPath(import.meta.url), "../../..");
const SHOT = process.argv[2] ?? join(ROOT, "target", "web-demo.png");
const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
// Colour images from two GPUs: f32 sums in other orders move a few pixels by a level or two
// of the 8-bit map. Bounds on the per-channel absolute difference, in levels of 255.
const MEAN_MAX = 1.0;
const WITHIN = 4;
const WITHIN_SHARE = 0.99;

const TYPES = {
  ".html": "text/html", ".js": "text/javascript", ".css": "text/css", ".wasm": "application/wasm",
  ".png": "image/png", ".jpg": "image/jpeg", ".tflite": "application/octet-stream",
  ".safetensors": "application/octet-stream", ".json": "application/json",
};

// tests/common/mod.rs `fill`: element i of tensor `name` is `offset + scale * (2u - 1)` in f32.
const M64 = (1n << 64n) - 1n;
function fill(name, count, scale64, offset64) {
  const [scale, offset] = [Math.fround(scale64), Math.fround(offset64)];
  let h = 0xcbf29ce484222325n;
  for (const b of Buffer.from(name)) h = ((h ^ BigInt(b)) * 0x100000001b3n) & M64;
  const out = new Float32Array(count);
  for (let i = 0; i < count; i++) {
    let z = (h + BigInt(i + 1) * 0x9e3779b97f4a7c15n) & M64;
    z = ((z ^ (z >> 30n)) * 0xbf58476d1ce4e5b9n) & M64;
    z = ((z ^ (z >> 27n)) * 0x94d049bb133111ebn) & M64;
    z ^= z >> 31n;
    const t = 2 * (Number(z >> 40n) * 2 ** -24) - 1;
    out[i] = Math.fround(offset + Math.fround(scale * t));
  }
  return out;
}

// tests/data/tfckpt's DSNet checkpoint as tests/tf_checkpoint.rs rebuilds it (skeleton, holes,
// SHA-256), packed as a stored .zip of omeganet/{omeganet.index, omeganet.data-00000-of-00001}.
async function dsnetZip() {
  const dir = join(ROOT, "tests/data/tfckpt");
  const skel = await readFile(join(dir, "omeganet.data.skel"));
  const meta = JSON.parse(await readFile(join(dir, "omeganet.data.json"), "utf8"));
  const parts = [];
  let from = 0, len = 0;
  for (const [at, name, n, scale, offset] of meta.holes) {
    const take = at - len;
    parts.push(skel.subarray(from, from + take));
    from += take;
    parts.push(Buffer.from(fill(name, n, scale, offset).buffer));
    len = at + 4 * n;
  }
  parts.push(skel.subarray(from));
  const data = Buffer.concat(parts);
  if (createHash("sha256").update(data).digest("hex") !== meta.sha256) {
    throw new Error("the rebuilt DSNet checkpoint differs from TensorFlow's");
  }
  const files = [["omeganet/omeganet.index", await readFile(join(dir, "omeganet.index"))],
                 ["omeganet/omeganet.data-00000-of-00001", data]];
  return storedZip(files);
}

// A zip of `files` ([name, bytes]), stored (no compression).
function storedZip(files) {
  const crcTable = Array.from({ length: 256 }, (_, n) => {
    let c = n;
    for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
    return c >>> 0;
  });
  const crc32 = (b) => {
    let c = 0xffffffff;
    for (const x of b) c = crcTable[(c ^ x) & 0xff] ^ (c >>> 8);
    return (c ^ 0xffffffff) >>> 0;
  };
  const locals = [], centrals = [];
  let offset = 0;
  for (const [name, body] of files) {
    const n = Buffer.from(name), crc = crc32(body);
    const local = Buffer.alloc(30);
    local.writeUInt32LE(0x04034b50, 0); local.writeUInt16LE(20, 4);
    local.writeUInt32LE(crc, 14); local.writeUInt32LE(body.length, 18);
    local.writeUInt32LE(body.length, 22); local.writeUInt16LE(n.length, 26);
    const central = Buffer.alloc(46);
    central.writeUInt32LE(0x02014b50, 0); central.writeUInt16LE(20, 4); central.writeUInt16LE(20, 6);
    central.writeUInt32LE(crc, 16); central.writeUInt32LE(body.length, 20);
    central.writeUInt32LE(body.length, 24); central.writeUInt16LE(n.length, 28);
    central.writeUInt32LE(offset, 42);
    locals.push(local, n, body);
    centrals.push(central, n);
    offset += 30 + n.length + body.length;
  }
  const dirBytes = Buffer.concat(centrals);
  const end = Buffer.alloc(22);
  end.writeUInt32LE(0x06054b50, 0); end.writeUInt16LE(files.length, 8);
  end.writeUInt16LE(files.length, 10); end.writeUInt32LE(dirBytes.length, 12);
  end.writeUInt32LE(offset, 16);
  return Buffer.concat([...locals, dirBytes, end]);
}

const server = createServer(async (req, res) => {
  let path = normalize(join(ROOT, decodeURIComponent(new URL(req.url, "http://x").pathname)));
  if (!path.startsWith(ROOT)) return res.writeHead(403).end();
  if (path.endsWith("/")) path = join(path, "index.html");
  try {
    const body = await readFile(path);
    res.writeHead(200, { "content-type": TYPES[extname(path)] ?? "application/octet-stream" });
    res.end(body);
  } catch {
    res.writeHead(404).end();
  }
});
await new Promise((ok) => server.listen(0, "127.0.0.1", ok));
const base = `http://127.0.0.1:${server.address().port}`;

const browser = await chromium.launch({
  executablePath: CHROMIUM,
  args: ["--headless=new", "--no-sandbox", "--enable-unsafe-webgpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic"],
});
let failed = false;
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 620 } });
  page.on("console", (m) => m.type() === "error" && console.error(`page: ${m.text()}`));
  await page.goto(`${base}/web/?model=pydnet-v1&photo=table.png`);
  const check = async (what, reference) => {
    await page.waitForSelector("body[data-state=done], body[data-state=error]", { timeout: 300000 });
    const status = await page.textContent("#status");
    if ((await page.getAttribute("body", "data-state")) === "error") throw new Error(status);
    const stats = await page.evaluate(async (src) => {
      const c = document.getElementById("depth");
      const got = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
      const img = new Image();
      img.src = src;
      await img.decode();
      if (img.naturalWidth !== c.width || img.naturalHeight !== c.height) {
        return { error: `canvas ${c.width}x${c.height}, reference ${img.naturalWidth}x${img.naturalHeight}` };
      }
      const r = new OffscreenCanvas(c.width, c.height).getContext("2d");
      r.drawImage(img, 0, 0);
      const want = r.getImageData(0, 0, c.width, c.height).data;
      let sum = 0, within = 0, n = 0, lo = 255, hi = 0;
      for (let i = 0; i < got.length; i += 4) {
        for (let k = 0; k < 3; k++) {
          const d = Math.abs(got[i + k] - want[i + k]);
          sum += d; n++;
          if (d <= 4) within++;
          lo = Math.min(lo, got[i + k]); hi = Math.max(hi, got[i + k]);
        }
      }
      return { mean: sum / n, within: within / n, range: [lo, hi], ...window.wgdepth };
    }, `${base}/${reference}`);
    if (stats.error) throw new Error(`${what}: ${stats.error}`);
    console.log(`${what}: ${status}`);
    console.log(`${what}: mean |diff| ${stats.mean.toFixed(3)} levels, ${(100 * stats.within).toFixed(2)}% within ${WITHIN}, canvas values ${stats.range[0]}..${stats.range[1]}`);
    if (stats.range[1] - stats.range[0] < 64) throw new Error(`${what}: the canvas is blank or flat`);
    if (!(stats.mean <= MEAN_MAX && stats.within >= WITHIN_SHARE)) {
      throw new Error(`${what}: differs from ${reference} (mean ${stats.mean}, ${stats.within} within ${WITHIN}; bounds ${MEAN_MAX}, ${WITHIN_SHARE})`);
    }
    return stats;
  };
  await check("depth", "data/results/table_depth.png");
  await page.screenshot({ path: SHOT });
  console.log(`screenshot: ${SHOT}`);
  await page.evaluate(() => { document.body.dataset.state = "loading"; });
  await page.check("#bokeh");
  await check("bokeh", "data/results/table_bokeh.png");
  // A network that is not bundled waits for its file, then runs the one the user brings:
  // MiDaS small's architecture at 1/16 width (tests/data/onnx/midas_small_1_16.onnx), against
  // `wgdepth run --model midas-small --weights` of it (data/results/table_midas_small_1_16.png).
  await page.evaluate(() => { document.body.dataset.state = "loading"; });
  await page.uncheck("#bokeh");
  await page.waitForSelector("body[data-state=done]", { timeout: 300000 });
  await page.evaluate(() => { document.body.dataset.state = "loading"; });
  await page.selectOption("#model", "midas-small");
  await page.waitForSelector("body[data-state=waiting]", { timeout: 60000 });
  const prompt = await page.textContent("#status");
  if (!prompt.includes("midas-small is not bundled") || await page.isHidden("#bring")) {
    throw new Error(`no file prompt for midas-small: ${prompt}`);
  }
  console.log(`midas-small before its file: ${prompt}`);
  await page.setInputFiles("#weights", join(ROOT, "tests/data/onnx/midas_small_1_16.onnx"));
  const m = await check("midas-small", "data/results/table_midas_small_1_16.png");
  if (m.model !== "midas-small" || m.width !== 96 || m.height !== 64) {
    throw new Error(`midas-small ran as ${m.model} at ${m.width}x${m.height}`);
  }
  // DSNet from a .zip of its TensorFlow checkpoint (the synthetic one tests/tf_checkpoint.rs
  // runs), against `wgdepth run --model dsnet --weights` of it (data/results/table_dsnet.png).
  await page.evaluate(() => { document.body.dataset.state = "loading"; });
  await page.selectOption("#model", "dsnet");
  await page.waitForSelector("body[data-state=waiting]", { timeout: 60000 });
  const zip = await dsnetZip();
  await page.setInputFiles("#weights", { name: "omeganet.zip", mimeType: "application/zip", buffer: zip });
  const d = await check("dsnet", "data/results/table_dsnet.png");
  if (d.model !== "dsnet" || d.width !== 640 || d.height !== 192) {
    throw new Error(`dsnet ran as ${d.model} at ${d.width}x${d.height}`);
  }
} catch (e) {
  console.error(`page test FAILED: ${e.message}`);
  failed = true;
} finally {
  await browser.close();
  server.close();
}
console.log(failed ? "page test: FAILED" : "page test: ok");
process.exit(failed ? 1 : 0);
