// Renders one job in Filament's WebAssembly build and reads the frame back as linear floats.
//
// The view draws into an RGBA16F colour texture (with a depth texture), post-processing off, so a
// pixel is the shaded radiance times the camera's exposure, which is set to 1: no tone mapping,
// no dithering, no output transfer function. WebGL 2 cannot ask Filament for its texture, so the
// page notes the RGBA16F texture of the job's size when Filament allocates it (texStorage2D) and
// reads it through a framebuffer of its own with readPixels(RGBA, FLOAT) (EXT_color_buffer_float).
// tests/engine/README.md says why each setting is what it is.

"use strict";

const messages = [];
for (const level of ["log", "warn", "error"]) {
  const original = console[level].bind(console);
  console[level] = (...args) => {
    messages.push(`${level}: ${args.join(" ")}`);
    original(...args);
  };
}

let target = null;
let targetSize = null;
const storage = WebGL2RenderingContext.prototype.texStorage2D;
WebGL2RenderingContext.prototype.texStorage2D = function (kind, levels, format, width, height) {
  storage.call(this, kind, levels, format, width, height);
  if (targetSize && kind === this.TEXTURE_2D && format === this.RGBA16F &&
      width === targetSize[0] && height === targetSize[1]) {
    target = this.getParameter(this.TEXTURE_BINDING_2D);
  }
};

async function bytes(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  return new Uint8Array(await response.arrayBuffer());
}

function nextFrame() {
  return new Promise((resolve) => requestAnimationFrame(resolve));
}

function readTarget(gl, width, height) {
  const previous = gl.getParameter(gl.READ_FRAMEBUFFER_BINDING);
  const framebuffer = gl.createFramebuffer();
  gl.bindFramebuffer(gl.READ_FRAMEBUFFER, framebuffer);
  gl.framebufferTexture2D(gl.READ_FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, target, 0);
  const pixels = new Float32Array(width * height * 4);
  gl.readPixels(0, 0, width, height, gl.RGBA, gl.FLOAT, pixels);
  gl.bindFramebuffer(gl.READ_FRAMEBUFFER, previous);
  gl.deleteFramebuffer(framebuffer);
  return pixels;
}

function base64(floats) {
  const view = new Uint8Array(floats.buffer);
  let text = "";
  for (let i = 0; i < view.length; i += 0x8000) {
    text += String.fromCharCode.apply(null, view.subarray(i, i + 0x8000));
  }
  return btoa(text);
}

function setCamera(camera, job) {
  const Projection = Filament.Camera$Projection;
  const extent = job.halfExtent;
  if (job.fov === null) {
    camera.setProjection(Projection.ORTHO, -extent, extent, -extent, extent, 0.1, 100.0);
    camera.lookAt([0, 0, 10], [0, 0, 0], [0, 1, 0]);
  } else {
    // pbrtool's pinhole: the sphere's silhouette fills 1/halfExtent of the half field of view
    const half = Math.tan(job.fov * Math.PI / 360);
    const distance = 1.0 / Math.sin(Math.atan(half / extent));
    camera.setProjectionFov(job.fov, 1.0, 0.05, 100.0, Filament.Camera$Fov.VERTICAL);
    camera.lookAt([0, 0, distance], [0, 0, 0], [0, 1, 0]);
  }
  camera.setExposureDirect(1.0);
}

async function loadAsset(engine, scene, url) {
  const loader = engine.createAssetLoader();
  const asset = loader.createAsset(await bytes(url));
  if (!asset) throw new Error(`gltfio could not load ${url}`);
  await new Promise((resolve) => asset.loadResources(resolve, null, new URL(url, document.baseURI).href, 1));
  scene.addEntities(asset.getEntities());
  return asset;
}

async function lighting(engine, scene, job) {
  if (job.ibl) {
    const bundle = await bytes(job.ibl);
    const reflections = engine.createTextureFromKtx1(bundle);
    const builder = Filament.IndirectLight.Builder().reflections(reflections).intensity(job.intensity);
    const light = engine.createIblFromKtx1(bundle);  // parses the `sh` key into light.shfloats
    if (job.sh !== false) builder.irradianceSh(3, job.sh || light.shfloats);
    scene.setIndirectLight(builder.build(engine));
  }
  if (job.sky) {
    scene.setSkybox(engine.createSkyFromKtx1(await bytes(job.sky)));
  }
}

async function renderJob(job) {
  const [width, height] = [job.width, job.height];
  targetSize = [width, height];
  const canvas = document.createElement("canvas");
  canvas.width = width;
  canvas.height = height;
  document.body.appendChild(canvas);
  at("Engine.create");
  const engine = Filament.Engine.create(canvas);
  const gl = canvas.getContext("webgl2");
  const scene = engine.createScene();
  const renderer = engine.createRenderer();
  const swapChain = engine.createSwapChain();
  const view = engine.createView();
  const camera = engine.createCamera(Filament.EntityManager.get().create());

  const Usage = Filament.Texture$Usage;
  const color = Filament.Texture.Builder().width(width).height(height).levels(1)
    .usage(Usage.COLOR_ATTACHMENT.value | Usage.SAMPLEABLE.value)
    .format(Filament.Texture$InternalFormat.RGBA16F).build(engine);
  const depth = Filament.Texture.Builder().width(width).height(height).levels(1)
    .usage(Usage.DEPTH_ATTACHMENT.value)
    .format(Filament.Texture$InternalFormat.DEPTH32F).build(engine);
  const Attachment = Filament.RenderTarget$AttachmentPoint;
  const renderTarget = Filament.RenderTarget.Builder()
    .texture(Attachment.COLOR0, color).texture(Attachment.DEPTH, depth).build(engine);

  view.setRenderTarget(renderTarget);
  view.setViewport([0, 0, width, height]);
  view.setScene(scene);
  view.setCamera(camera);
  view.setPostProcessingEnabled(false);
  view.setAntiAliasing(Filament.View$AntiAliasing.NONE);
  renderer.setClearOptions({ clearColor: [0, 0, 0, 0], clear: true });
  setCamera(camera, job);

  at("lighting");
  await lighting(engine, scene, job);
  at("glTF");
  if (job.gltf) await loadAsset(engine, scene, job.gltf);

  // frames until two read-backs agree (shaders compile on the first frames)
  let previous = null;
  for (let frame = 0; frame < job.maxFrames; frame++) {
    at(`frame ${frame}`);
    renderer.render(swapChain, view);
    await nextFrame();
    if (!target) continue;
    const pixels = readTarget(gl, width, height);
    if (previous && pixels.every((value, i) => value === previous[i])) {
      return { pixels: base64(pixels), frames: frame + 1, messages };
    }
    previous = pixels;
  }
  throw new Error(`no stable frame in ${job.maxFrames} frames` + (target ? "" : " (no RGBA16F target seen)"));
}

let stage = "loading";
function at(name) {
  stage = name;
}

// starts a job; its result (or error) lands in window.result, `window.stage` says how far it got
window.startJob = (job) => {
  window.result = null;
  const run = async () => {
    at("Filament.init");
    await new Promise((resolve) => Filament.init([], resolve));
    return await renderJob(job);
  };
  run().then((result) => { window.result = result; },
             (error) => { window.result = { error: String(error && error.stack || error), messages }; });
};
window.jobStage = () => stage;
window.engineMessages = messages;
