// The preview page's wiring: load once, then follow the change feed tile by tile.
//
// Load: GET /api/scene (atlas, lights, objects), open GET /api/events and wait for its hello,
// then GET /api/lightmap.png once (its X-Relight-Version says which version it shows) and
// GET /api/scene.glb. From then on the page follows the change protocol (docs/protocol.md):
// whenever a newer version exists (its own change answered, or an event), it asks for
// everything that changed since the version it shows in one request, GET /api/bundle?since=V
// with If-None-Match, and patches the tiles in it into the WebGL texture (texSubImage2D) and
// the atlas canvas; a bundle may bring the whole light map instead, when that is smaller.
//
// Catch-ups run one at a time, and one that finds the page already at the version it was
// asked for sends nothing: one request per change at most, fewer when changes come fast. A
// change made elsewhere also brings GET /api/state to show the new settings. A tile is only
// replaced by a newer content version, so a late answer never paints an older tile.
//
// `window.__relight` exposes what the browser tests read: readiness, the version shown,
// the time of the last input and of the last patch (performance.now() milliseconds).

import * as api from './api.js';
import { AtlasView } from './atlas.js';
import { parseGlb } from './glb.js';
import { Panel } from './panel.js';
import { Viewer } from './viewer.js';

const page = {
  ready: false,
  /** The newest version whose tiles the page has put on screen. */
  version: 0,
  lastInputAt: null,
  lastPatchedAt: null,
  /** When the last change's steps were done (performance.now()): its PATCH answered, its
   * bundle asked for, answered, fetched and decoded, its tiles drawn. */
  lastTimings: null,
  lastFrameAt: null,
  lastPatch: null,
  errors: [],
  readAtlas: () => null,
};
window.__relight = page;

const $ = (selector) => document.querySelector(selector);

function report(error) {
  const text = error instanceof Error ? error.message : String(error);
  page.errors.push(text);
  console.error(text);
  panel?.showMessage(text, true);
}

let panel = null;

async function main() {
  const scene = await api.getScene();
  const atlas = scene.atlas;
  $('#atlas-caption').textContent =
    `light-map atlas · ${atlas.width}×${atlas.height} in ${atlas.tiles_x}×${atlas.tiles_y} tiles of ${atlas.tile_size}² · changed tiles flash`;
  const atlasView = new AtlasView($('#atlas'), $('#atlas-overlay'), atlas);
  page.readAtlas = () => atlasView.pixels();

  let viewer = null;
  try {
    viewer = new Viewer($('#viewer'), atlas);
  } catch (error) {
    showViewerNote(`3D view unavailable: ${error.message}`);
  }
  page.viewer = viewer;

  /** Versions this page's own changes made (their settings come with the answer). */
  const own = new Set();
  /** This page's changes not yet answered. */
  const pending = new Set();
  let loadedVersion = -1;
  /** The server's epoch (ETags are `"EPOCH-V"`), from the first full load. */
  let epoch = '';
  /** Content version (ETag) of every tile the page holds, by `tx,ty`. */
  const tileVersions = new Map();

  const applySettings = (state) => {
    panel.showState(state);
    if (!viewer) return;
    for (const [name, visible] of Object.entries(state.objects)) viewer.setObjectVisible(name, visible.visible);
    for (const [name, setting] of Object.entries(state.lights)) viewer.setLight(name, setting);
  };

  let shownStateVersion = scene.version;
  const showState = (state) => {
    if (state.version < shownStateVersion) return;
    shownStateVersion = state.version;
    applySettings(state);
  };

  /** The steps of the change being followed, for `lastTimings`. */
  let timings = {};
  const markPatched = (version, tiles) => {
    timings.drawn = performance.now();
    page.lastTimings = timings;
    timings = {};
    // The 3D view draws its patched texture in the next frame (a page in the background,
    // whose frames are throttled, does not draw at all until it is shown).
    viewer?.requestFrame();
    atlasView.flash(tiles);
    page.version = Math.max(page.version, version);
    page.lastPatchedAt = performance.now();
    page.lastPatch = { version, tiles, at: page.lastPatchedAt };
    requestAnimationFrame(() => { page.lastFrameAt = performance.now(); });
  };

  // Raw pixels by default: the page is usually beside the server, where a decode per tile
  // costs more than the bytes; `?tiles=png` asks for PNG files (docs/protocol.md).
  const tileFormat = new URLSearchParams(location.search).get('tiles') === 'png' ? 'png' : 'rgba';
  /** Brings the page to at least `version` with one bundle. */
  const catchUp = async (version) => {
    if (page.version >= version) return;
    const bundle = await api.getBundle(page.version, epoch, tileFormat);
    timings.requested = bundle.requestedAt;
    timings.responded = bundle.respondedAt;
    timings.fetched = bundle.fetchedAt;
    timings.decoded = performance.now();
    if (bundle.whole) {
      atlasView.setLightmap(bundle.whole);
      viewer?.setLightmap(bundle.whole);
      bundle.whole.close();
      tileVersions.clear();
      markPatched(bundle.version, []);
      return;
    }
    const size = atlas.tile_size;
    const patched = [];
    for (const tile of bundle.tiles) {
      const key = `${tile.tx},${tile.ty}`;
      // An answer older than the tile the page holds must not overwrite it.
      if (tile.version >= (tileVersions.get(key) ?? 0)) {
        tileVersions.set(key, tile.version);
        viewer?.patch(tile.tx * size, tile.ty * size, tile.image);
        atlasView.patch(tile.tx * size, tile.ty * size, tile.image);
        patched.push([tile.tx, tile.ty]);
      }
      tile.image.close?.();
    }
    markPatched(bundle.version, patched);
  };
  let syncing = Promise.resolve();
  /** Queues a catch-up to `version`; resolves when the page shows it (or a newer one). */
  const follow = (version) => {
    syncing = syncing.then(() => catchUp(version)).catch(report);
    return syncing;
  };

  const send = async (request) => {
    const answer = request().then((applied) => {
      if (applied.changed) own.add(applied.version);
      return applied;
    });
    pending.add(answer);
    try {
      const applied = await answer;
      timings.answered = performance.now();
      pending.delete(answer);
      // Ask for the tiles first: the panel can be updated while they are on their way. The
      // 3D view draws the new settings with the new light map, once.
      const patched = applied.changed ? follow(applied.version) : null;
      if (patched) viewer?.hold();
      try {
        panel.showMessage('');
        showState(applied.state);
        panel.showChange({ version: applied.version, dirty: applied.png_tiles.length, recompositeMs: applied.recomposite_ms, own: true });
        await patched;
      } finally {
        viewer?.release();
      }
    } catch (error) {
      pending.delete(answer);
      report(error);
      // Show the server's state again, so a refused change does not look applied.
      api.getState().then(showState, report);
    }
  };

  panel = new Panel($('#panel'), scene, {
    light: (name, change) => send(() => api.patchLight(name, change)),
    object: (name, change) => send(() => api.patchObject(name, change)),
  });
  applySettings({ version: scene.version, lights: Object.fromEntries(scene.lights.map((l) => [l.name, l])), objects: Object.fromEntries(scene.objects.map((o) => [o.name, o])) });

  // Change events, held until the first full load is in place.
  let releaseQueue;
  const loaded = new Promise((resolve) => { releaseQueue = resolve; });
  let lastEventVersion = null;
  const onChange = (change) => {
    lastEventVersion = Math.max(lastEventVersion ?? 0, change.version);
    loaded.then(async () => {
      if (change.version <= loadedVersion) return;
      // Our own change may be in flight: its answer brings its settings, so wait for it.
      await Promise.allSettled([...pending]);
      const elsewhere = !own.has(change.version);
      if (elsewhere) panel.showChange({ version: change.version, dirty: (change.png_tiles ?? change.tiles).length, recompositeMs: null, own: false });
      await Promise.all([follow(change.version), elsewhere ? api.getState().then(showState) : null]);
    }).catch(report);
  };
  let firstHello = null;
  const hello = new Promise((resolve) => { firstHello = resolve; });
  api.followEvents({
    onHello: (version) => {
      panel.showMessage('');
      if (firstHello) {
        firstHello(version);
        firstHello = null;
        return;
      }
      // Reconnected to a server that started again (its versions start over): load anew.
      if (version < page.version) {
        window.location.reload();
        return;
      }
      // Reconnected: catch up on whatever changed while the feed was down.
      const since = lastEventVersion ?? loadedVersion;
      if (version > since) api.getChanges(since).then(onChange, report);
    },
    onChange,
    onTrouble: (text) => panel.showMessage(text, true),
  });

  await hello;
  const [lightmap, glb] = await Promise.all([
    api.getLightmap(),
    api.getSceneGlb().catch((error) => ({ error })),
  ]);
  loadedVersion = lightmap.version;
  epoch = lightmap.epoch;
  atlasView.setLightmap(lightmap.image);
  if (viewer) {
    viewer.setLightmap(lightmap.image);
    viewer.setExposure(Number($('#exposure').value), scene.png_exposure);
    if (glb.error) {
      showViewerNote(`3D view unavailable: ${glb.error.message}`);
    } else {
      const parsed = parseGlb(glb);
      viewer.setScene(parsed);
      page.meshCount = parsed.meshes.length;
    }
    viewer.render();
  }
  lightmap.image.close();
  atlasView.drawOverlay();
  page.version = loadedVersion;
  if (loadedVersion > scene.version) showState(await api.getState());
  panel.showChange({ version: loadedVersion, dirty: 0, recompositeMs: 0, own: false });
  $('#change-status').textContent = `version ${loadedVersion} · loaded`;
  releaseQueue();

  const exposure = $('#exposure');
  const showExposure = () => {
    $('#exposure-value').textContent = `${Number(exposure.value) >= 0 ? '+' : ''}${Number(exposure.value).toFixed(1)} EV`;
    viewer?.setExposure(Number(exposure.value), scene.png_exposure);
  };
  exposure.addEventListener('input', showExposure);
  showExposure();
  page.ready = true;
}

function showViewerNote(text) {
  const note = $('#viewer-note');
  note.textContent = text;
  note.hidden = false;
}

main().catch(report);
