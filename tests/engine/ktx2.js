// How the viewers on this page take a KTX2 cube map: Khronos' libktx (the glTF Sample Viewer's
// KTX reader), three.js's KTX2Loader and Filament's Ktx2Reader. Each probe returns what the viewer made of the file, for the test to judge.

import * as THREE from "three";
import { KTX2Loader } from "/three/examples/jsm/loaders/KTX2Loader.js";

async function bytes(url) {
  const response = await fetch(url);
  if (!response.ok) throw new Error(`${url}: HTTP ${response.status}`);
  return new Uint8Array(await response.arrayBuffer());
}

async function three(url) {
  const renderer = new THREE.WebGLRenderer();
  const loader = new KTX2Loader().setTranscoderPath("/three/examples/jsm/libs/basis/").detectSupport(renderer);
  const texture = await loader.loadAsync(url);
  const first = texture.mipmaps && texture.mipmaps.length ? texture.mipmaps[0] : texture.image;
  return {
    kind: texture.constructor.name, cube: texture.isCubeTexture === true,
    width: first.width, height: first.height, levels: (texture.mipmaps || []).length,
    texels: first.data ? first.data.length : null, revision: THREE.REVISION,
  };
}

async function filament(url) {
  await new Promise((resolve) => Filament.init([], resolve));
  const canvas = document.createElement("canvas");
  document.body.appendChild(canvas);
  const engine = Filament.Engine.create(canvas);
  const texture = engine.createTextureFromKtx2(await bytes(url));
  return { loaded: !!texture, messages: window.engineMessages.slice() };
}

function base64(floats) {
  const view = new Uint8Array(floats.buffer);
  let text = "";
  for (let i = 0; i < view.length; i += 0x8000) text += String.fromCharCode.apply(null, view.subarray(i, i + 0x8000));
  return btoa(text);
}

// Khronos' libktx (KTX-Software's JavaScript build, as the glTF Sample Viewer ships and uses it):
// upload the file to WebGL 2, then read every face of every level back as floats
async function libktx(url, levels) {
  const canvas = document.createElement("canvas");
  const gl = canvas.getContext("webgl2");
  gl.getExtension("EXT_color_buffer_float");
  const ktx = await LIBKTX({ preinitializedWebGLContext: gl });
  ktx.GL.makeContextCurrent(ktx.GL.createContext(null, { majorVersion: 2.0 }));
  const texture = new ktx.ktxTexture(await bytes(url));
  const upload = texture.glUpload();
  const result = { cube: upload.target === gl.TEXTURE_CUBE_MAP, glError: upload.error, width: texture.baseWidth,
                   levels: [] };
  if (!result.cube) return result;
  const framebuffer = gl.createFramebuffer();
  gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
  for (let k = 0; k < levels; k++) {
    const size = Math.max(texture.baseWidth >> k, 1);
    const faces = [];
    for (let face = 0; face < 6; face++) {
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_CUBE_MAP_POSITIVE_X + face,
                              upload.texture, k);
      const pixels = new Float32Array(size * size * 4);
      gl.readPixels(0, 0, size, size, gl.RGBA, gl.FLOAT, pixels);
      faces.push(base64(pixels));
    }
    result.levels.push(faces);
  }
  return result;
}

const SKY_VERTEX = `#version 300 es
void main() { gl_Position = vec4(float((gl_VertexID & 1) << 2) - 1.0, float((gl_VertexID & 2) << 1) - 1.0, 0.0, 1.0); }`;
const SKY_FRAGMENT = `#version 300 es
precision highp float;
uniform samplerCube sky;
uniform vec2 size;
uniform float halfFov;
out vec4 color;
void main() {
  vec2 ndc = gl_FragCoord.xy / size * 2.0 - 1.0;  // a pinhole at +Z looking at -Z, +Y up
  color = vec4(textureLod(sky, normalize(vec3(ndc * halfFov, -1.0)), 0.0).rgb, 1.0);
}`;

function program(gl) {
  const made = gl.createProgram();
  for (const [kind, source] of [[gl.VERTEX_SHADER, SKY_VERTEX], [gl.FRAGMENT_SHADER, SKY_FRAGMENT]]) {
    const shader = gl.createShader(kind);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(shader));
    gl.attachShader(made, shader);
  }
  gl.linkProgram(made);
  if (!gl.getProgramParameter(made, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(made));
  return made;
}

// the environment behind a pinhole camera, sampled from the cube libktx uploaded (level 0,
// bilinear), into an RGBA32F target read back as floats: what a viewer's skybox shows
async function libktxSky(url, pixels, fov) {
  const canvas = document.createElement("canvas");
  const gl = canvas.getContext("webgl2");
  gl.getExtension("EXT_color_buffer_float");
  const ktx = await LIBKTX({ preinitializedWebGLContext: gl });
  ktx.GL.makeContextCurrent(ktx.GL.createContext(null, { majorVersion: 2.0 }));
  const upload = new ktx.ktxTexture(await bytes(url)).glUpload();
  if (upload.target !== gl.TEXTURE_CUBE_MAP) return { cube: false };
  gl.bindTexture(gl.TEXTURE_CUBE_MAP, upload.texture);
  gl.texParameteri(gl.TEXTURE_CUBE_MAP, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
  gl.texParameteri(gl.TEXTURE_CUBE_MAP, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
  const target = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, target);
  gl.texStorage2D(gl.TEXTURE_2D, 1, gl.RGBA32F, pixels, pixels);
  const framebuffer = gl.createFramebuffer();
  gl.bindFramebuffer(gl.FRAMEBUFFER, framebuffer);
  gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, target, 0);
  const sky = program(gl);
  gl.useProgram(sky);
  gl.activeTexture(gl.TEXTURE0);
  gl.bindTexture(gl.TEXTURE_CUBE_MAP, upload.texture);
  gl.uniform1i(gl.getUniformLocation(sky, "sky"), 0);
  gl.uniform2f(gl.getUniformLocation(sky, "size"), pixels, pixels);
  gl.uniform1f(gl.getUniformLocation(sky, "halfFov"), Math.tan(fov * Math.PI / 360));
  gl.viewport(0, 0, pixels, pixels);
  gl.drawArrays(gl.TRIANGLES, 0, 3);
  const out = new Float32Array(pixels * pixels * 4);
  gl.readPixels(0, 0, pixels, pixels, gl.RGBA, gl.FLOAT, out);
  return { cube: true, pixels: base64(out) };
}

window.probeKtx2 = async (viewer, url, levels, fov) => {
  try {
    if (viewer === "libktx") return await libktx(url, levels);
    if (viewer === "libktx-sky") return await libktxSky(url, levels, fov);
    return await (viewer === "three" ? three(url) : filament(url));
  } catch (error) {
    return { error: String(error && error.stack || error), messages: window.engineMessages.slice() };
  }
};
