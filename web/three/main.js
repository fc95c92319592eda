// The three.js example: an engine-style client of relight's change protocol
// (docs/protocol.md), in the fewest lines that do it properly.
//
// - The scene is /api/scene.glb through three's GLTFLoader: every mesh carries the light-map
//   atlas UVs as TEXCOORD_1, which three reads as the `uv1` attribute; the light map is bound
//   as each material's `lightMap` on channel 1.
// - The light map starts as /api/lightmap.png (the version it is at comes with it) and is
//   then kept current with one GET /api/bundle?since=V per change (If-None-Match "EPOCH-V"):
//   the changed tiles are copied into the GPU texture in place
//   (`WebGLRenderer.copyTextureToTexture`), or the whole atlas when the server sends it.
//   A 2D canvas holds the same texels, the page's readable copy of the light map.
// - Changes come from this page's checkboxes (PATCH) and from anyone else (GET /api/events);
//   both are followed one bundle at a time, and a tile is only ever replaced by a newer one.
// - The PNGs hold the server's tone-mapped sRGB (at its exposure): the texture is sRGB, and
//   MeshLambertMaterial's lightMap (irradiance × albedo / π) is scaled by π, so a texel shows
//   albedo × the served value. An engine that wants radiometric light would fetch EXR tiles.
//
// `window.__three` is for tests: readiness, version shown, the light map's pixels.

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import * as api from '/web/api.js';

const page = {
  ready: false,
  version: -1,
  errors: [],
  meshes: 0,
  lightMapped: 0,
  bundles: 0,
  lastInputAt: null,
  lastPatchedAt: null,
  /** The light map as the page holds it: RGBA bytes. */
  pixels: null,
};
window.__three = page;

const $ = (selector) => document.querySelector(selector);

function report(error) {
  const text = error instanceof Error ? error.message : String(error);
  page.errors.push(text);
  console.error(text);
  $('#status').textContent = text;
  $('#status').className = 'error';
}

async function main() {
  const scene = await api.getScene();
  const atlas = scene.atlas;

  const renderer = new THREE.WebGLRenderer({ canvas: $('#view'), antialias: true });
  renderer.setPixelRatio(window.devicePixelRatio);
  const world = new THREE.Scene();
  world.background = new THREE.Color(0x202020);
  const camera = new THREE.PerspectiveCamera(50, 1, 0.01, 1000);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.addEventListener('change', () => render());

  // The light map: a canvas (the page's copy) uploaded once, then patched on the GPU.
  const canvas = document.createElement('canvas');
  canvas.width = atlas.width;
  canvas.height = atlas.height;
  const context = canvas.getContext('2d', { willReadFrequently: true });
  const lightMap = new THREE.CanvasTexture(canvas);
  lightMap.channel = 1;
  lightMap.flipY = false;
  lightMap.colorSpace = THREE.SRGBColorSpace;
  lightMap.generateMipmaps = false;
  lightMap.minFilter = THREE.LinearFilter;
  lightMap.magFilter = THREE.LinearFilter;
  page.pixels = () => context.getImageData(0, 0, atlas.width, atlas.height).data;

  const first = await api.getLightmap();
  let epoch = first.epoch;
  context.drawImage(first.image, 0, 0);
  first.image.close();
  lightMap.needsUpdate = true;
  page.version = first.version;

  // The geometry, light-mapped.
  const gltf = await new GLTFLoader().loadAsync('/api/scene.glb');
  const objectMeshes = new Map();
  const emitters = new Map();
  gltf.scene.traverse((node) => {
    if (!node.isMesh) return;
    page.meshes += 1;
    const authored = node.material;
    const material = new THREE.MeshLambertMaterial({
      color: authored.color,
      side: authored.side,
      lightMap,
      lightMapIntensity: Math.PI,
    });
    if (node.geometry.getAttribute('uv1')) page.lightMapped += 1;
    node.material = material;
    const { relight_object: object, relight_area_light: light } = node.userData ?? {};
    if (object) objectMeshes.set(object, [...(objectMeshes.get(object) ?? []), node]);
    if (light) emitters.set(light, [...(emitters.get(light) ?? []), { material, emissive: authored.emissive.clone() }]);
  });
  world.add(gltf.scene);

  const bounds = new THREE.Box3().setFromObject(gltf.scene);
  const centre = bounds.getCenter(new THREE.Vector3());
  const radius = bounds.getSize(new THREE.Vector3()).length() / 2 || 1;
  camera.position.copy(centre).add(new THREE.Vector3(0.6, 0.5, 1).normalize().multiplyScalar(radius * 1.8));
  camera.near = radius / 100;
  camera.far = radius * 100;
  controls.target.copy(centre);
  controls.update();

  function render() {
    const view = renderer.domElement;
    const width = view.clientWidth;
    const height = view.clientHeight;
    if (view.width !== Math.round(width * renderer.getPixelRatio()) || view.height !== Math.round(height * renderer.getPixelRatio())) {
      renderer.setSize(width, height, false);
      camera.aspect = width / Math.max(height, 1);
      camera.updateProjectionMatrix();
    }
    renderer.render(world, camera);
  }
  new ResizeObserver(() => render()).observe(renderer.domElement);
  render();

  /** Shows a state: object meshes shown or hidden, emitters lit or dark, checkboxes. */
  const showState = (state) => {
    for (const [name, { visible }] of Object.entries(state.objects)) {
      for (const mesh of objectMeshes.get(name) ?? []) mesh.visible = visible;
      const box = document.getElementById(`object-${name}-visible`);
      if (box) box.checked = visible;
    }
    for (const [name, setting] of Object.entries(state.lights)) {
      for (const { material, emissive } of emitters.get(name) ?? []) {
        material.emissive.copy(setting.on ? emissive : new THREE.Color(0, 0, 0));
      }
      const box = document.getElementById(`light-${name}-on`);
      if (box) box.checked = setting.on;
    }
    render();
  };

  // One bundle at a time; a tile is only replaced by a newer one.
  const tileVersions = new Map();
  const upload = (image, x, y) => {
    const tile = new THREE.Texture(image);
    tile.flipY = false;
    tile.colorSpace = THREE.SRGBColorSpace;
    renderer.copyTextureToTexture(tile, lightMap, null, new THREE.Vector2(x, y));
    tile.dispose();
  };
  const catchUp = async (version) => {
    if (page.version >= version) return;
    const bundle = await api.getBundle(page.version, epoch);
    page.bundles += 1;
    if (bundle.whole) {
      context.clearRect(0, 0, atlas.width, atlas.height);
      context.drawImage(bundle.whole, 0, 0);
      bundle.whole.close();
      lightMap.needsUpdate = true;
      tileVersions.clear();
    } else {
      const size = atlas.tile_size;
      for (const tile of bundle.tiles) {
        const key = `${tile.tx},${tile.ty}`;
        if (tile.version >= (tileVersions.get(key) ?? 0)) {
          tileVersions.set(key, tile.version);
          context.clearRect(tile.tx * size, tile.ty * size, size, size);
          context.drawImage(tile.image, tile.tx * size, tile.ty * size);
          upload(tile.image, tile.tx * size, tile.ty * size);
        }
        tile.image.close();
      }
    }
    page.version = Math.max(page.version, bundle.version);
    render();
    page.lastPatchedAt = performance.now();
    $('#status').textContent = `version ${page.version}`;
    $('#status').className = '';
  };
  let syncing = Promise.resolve();
  const follow = (version) => {
    syncing = syncing.then(() => catchUp(version)).catch(report);
    return syncing;
  };

  // Controls: a checkbox per light that can be switched and per object. Versions this page
  // made come with their state in the answer; the events of others' need a GET /api/state.
  const own = new Set();
  const pending = new Set();
  const send = async (request) => {
    const answer = request();
    pending.add(answer);
    try {
      const applied = await answer;
      if (applied.changed) own.add(applied.version);
      showState(applied.state);
      if (applied.changed) await follow(applied.version);
    } catch (error) {
      report(error);
      api.getState().then(showState, report);
    } finally {
      pending.delete(answer);
    }
  };
  const checkbox = (id, name, checked, onChange) => {
    const box = document.createElement('input');
    box.type = 'checkbox';
    box.id = id;
    box.checked = checked;
    box.addEventListener('change', (event) => {
      page.lastInputAt = event.timeStamp;
      onChange(box.checked);
    });
    const label = document.createElement('label');
    label.append(box, ` ${name}`);
    return label;
  };
  for (const light of scene.lights.filter((l) => !l.static)) {
    $('#lights').append(checkbox(`light-${light.name}-on`, light.name, light.on, (on) => send(() => api.patchLight(light.name, { on }))));
  }
  for (const object of scene.objects) {
    $('#objects').append(checkbox(`object-${object.name}-visible`, object.name, object.visible, (visible) => send(() => api.patchObject(object.name, { visible }))));
  }

  // Everyone else's changes.
  api.followEvents({
    onHello: (version) => {
      if (version < page.version) window.location.reload();
      else if (version > page.version) follow(version).then(() => api.getState().then(showState));
    },
    onChange: async (change) => {
      try {
        await Promise.allSettled([...pending]);
        if (own.has(change.version)) return;
        await follow(change.version);
        showState(await api.getState());
      } catch (error) {
        report(error);
      }
    },
    onTrouble: (text) => { $('#status').textContent = text; },
  });
  showState(await api.getState());
  $('#status').textContent = `version ${page.version} · ${page.meshes} meshes`;
  page.ready = true;
}

main().catch(report);
