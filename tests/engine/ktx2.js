// How the viewers on this page take a KTX2 cube map: three.js's KTX2Loader and Filament's
// Ktx2Reader. Each probe returns what the viewer made of the file, for the test to judge.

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

window.probeKtx2 = async (viewer, url) => {
  try {
    return await (viewer === "three" ? three(url) : filament(url));
  } catch (error) {
    return { error: String(error && error.stack || error), messages: window.engineMessages.slice() };
  }
};
