// The demo page: loads a trained network's own file (or one the user brings) into wgdepth's
// WebAssembly build, runs it on a photo or the webcam with WebGPU, and shows the colour depth map (or the bokeh) beside
// it with the frame time. URL parameters (for links and the page test): ?model=NAME&photo=FILE.
import init, { Depth } from "./pkg/wgdepth.js";

const WEIGHTS = {
  "pydnet-v1": "optimized_pydnet++.tflite",
  "fastdepth": "fastdepth_quant.tflite",
  "pydnet-kitti": "pydnet_kitti.tflite",
};

// The networks whose authors' files are not bundled: the user brings them (the file picker
// beside the network, or dropped on the page), and they never leave the page.
const BRING = {
  "midas-small": "its official midas_v21_small_256.onnx or .tflite (github.com/isl-org/MiDaS, MIT)",
  "monodepth2": "an official release .zip, e.g. mono_640x192.zip (github.com/nianticlabs/monodepth2, non-commercial)",
  "dsnet": "a .zip of Omega-Net's TensorFlow checkpoint (.index and .data-00000-of-00001; github.com/CVLAB-Unibo/omeganet, Apache-2.0)",
};

const $ = (id) => document.getElementById(id);
let brought = null; // { model, name, bytes } of the last file brought
const photo = $("photo");
const out = $("depth");
const params = new URLSearchParams(location.search);
let net = null;
let video = null;
let busy = false;
let gpuName = "";
const times = [];

function say(text, state) {
  $("status").textContent = text;
  $("status").classList.toggle("error", state === "error");
  if (state) document.body.dataset.state = state;
}

// The network `name` loaded, or null where it waits for the user's file.
async function network(name) {
  $("bring").hidden = !BRING[name];
  const file = WEIGHTS[name] ?? (brought?.model === name ? brought.name : null);
  if (net && net.model === name && net.file === file) return net;
  let bytes;
  if (WEIGHTS[name]) {
    say(`loading ${name}…`, "loading");
    const response = await fetch(`../weights/${file}`);
    if (!response.ok) throw new Error(`../weights/${file}: HTTP ${response.status}`);
    bytes = new Uint8Array(await response.arrayBuffer());
  } else if (BRING[name]) {
    if (!file) {
      say(`${name} is not bundled: choose ${BRING[name]} beside the network, or drop it here`, "waiting");
      return null;
    }
    say(`loading ${name} from ${file}…`, "loading");
    bytes = brought.bytes;
  } else {
    throw new Error(`unknown network '${name}'`);
  }
  if (net) net.free();
  net = null;
  net = await Depth.create(name, bytes, file, 0, 0);
  net.file = file;
  times.length = 0;
  return net;
}

// A network file the user brought (picker or drop), for the network chosen.
async function bring(f) {
  brought = { model: $("model").value, name: f.name, bytes: new Uint8Array(await f.arrayBuffer()) };
  await frame();
}

function median(v) {
  const s = [...v].sort((a, b) => a - b);
  return s[Math.floor(s.length / 2)];
}

// One frame of whatever the photo canvas holds.
async function frame() {
  if (busy) return;
  busy = true;
  try {
    const n = await network($("model").value);
    if (!n) return;
    const img = photo.getContext("2d").getImageData(0, 0, photo.width, photo.height);
    const bokeh = $("bokeh").checked;
    const t0 = performance.now();
    const rgba = await n.frame(img.data, img.width, img.height, bokeh);
    const ms = performance.now() - t0;
    times.push(ms);
    if (times.length > 30) times.shift();
    out.width = img.width;
    out.height = img.height;
    const pixels = new Uint8ClampedArray(rgba.buffer, rgba.byteOffset, rgba.length);
    out.getContext("2d").putImageData(new ImageData(pixels, img.width, img.height), 0, 0);
    $("caption").textContent = bokeh ? "bokeh (far side blurred)" : "depth (bright = near)";
    window.wgdepth = { model: n.model, width: n.width, height: n.height, adapter: gpuName || n.adapter,
                       frameMs: ms, medianMs: median(times) };
    say(`${n.model} at ${n.width}x${n.height} on ${gpuName || n.adapter}: frame ${ms.toFixed(1)} ms` +
        (times.length > 1 ? ` (median ${median(times).toFixed(1)} ms over ${times.length})` : ""), "done");
  } catch (e) {
    say(`error: ${e.message ?? e}`, "error");
    throw e;
  } finally {
    busy = false;
  }
}

function show(image) {
  photo.width = image.naturalWidth ?? image.videoWidth;
  photo.height = image.naturalHeight ?? image.videoHeight;
  photo.getContext("2d").drawImage(image, 0, 0);
}

async function loadPhoto(url) {
  stopWebcam();
  const image = new Image();
  image.src = url;
  await image.decode();
  show(image);
  await frame();
}

function stopWebcam() {
  if (!video) return;
  video.srcObject.getTracks().forEach((t) => t.stop());
  video = null;
  $("webcam").textContent = "Webcam";
}

async function webcam() {
  if (video) return stopWebcam();
  const stream = await navigator.mediaDevices.getUserMedia({ video: { width: 640, height: 480 } });
  video = document.createElement("video");
  video.srcObject = stream;
  video.muted = true;
  await video.play();
  $("webcam").textContent = "Stop webcam";
  const loop = async () => {
    if (!video) return;
    photo.width = video.videoWidth;
    photo.height = video.videoHeight;
    photo.getContext("2d").drawImage(video, 0, 0);
    await frame();
    requestAnimationFrame(loop);
  };
  loop();
}

async function main() {
  if (!navigator.gpu) throw new Error("this browser has no WebGPU (navigator.gpu is missing)");
  await init();
  // wgpu may not see the adapter's name; the page asks WebGPU directly, for the status line.
  const info = (await navigator.gpu.requestAdapter())?.info;
  if (info) gpuName = [info.vendor, info.architecture, info.description].filter(Boolean).join(" ");
  if (params.get("model")) $("model").value = params.get("model");
  if (params.get("photo")) $("sample").value = params.get("photo");
  $("model").onchange = () => frame();
  $("bokeh").onchange = () => frame();
  $("sample").onchange = () => loadPhoto(`../data/images/${$("sample").value}`);
  $("file").onchange = () => {
    const f = $("file").files[0];
    if (f) loadPhoto(URL.createObjectURL(f));
  };
  $("weights").onchange = () => $("weights").files[0] && bring($("weights").files[0]);
  // A dropped photo is shown; a dropped network file is the chosen network's.
  document.body.ondragover = (e) => e.preventDefault();
  document.body.ondrop = (e) => {
    e.preventDefault();
    const f = e.dataTransfer.files[0];
    if (!f) return;
    if (/\.(onnx|tflite|zip)$/i.test(f.name)) bring(f);
    else loadPhoto(URL.createObjectURL(f));
  };
  $("webcam").onclick = () => webcam().catch((e) => say(`webcam: ${e.message ?? e}`, "error"));
  await loadPhoto(`../data/images/${params.get("photo") ?? $("sample").value}`);
}

main().catch((e) => say(`error: ${e.message ?? e}`, "error"));
