// The preview page's wiring: load once, then follow the change feed tile by tile.
//
// Load: GET /api/scene (atlas, lights, objects), open GET /api/events and wait for its hello,
// then GET /api/lightmap.png once (its X-Relight-Version says which version it shows) and
// GET /api/scene.glb. From then on the page never fetches the whole light map again: each
// change names its tiles, and the page fetches exactly those (GET /api/tiles/TX/TY.png, with
// If-None-Match) and patches them into the WebGL texture (texSubImage2D) and the atlas canvas.
//
// A change this page makes is answered with its dirty tiles; the page fetches them at once
// and ignores the feed's event for that version. A change made elsewhere comes only as an
// event; the page fetches its tiles and GET /api/state to show the new settings. Every
// version's tiles are fetched once, and a tile is only replaced by a newer content version.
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

  /** Versions whose tiles are fetched (or were in the first full load). */
  const handled = new Set();
  let loadedVersion = -1;
  /** Changes this page has sent and not yet been answered for. */
  const pending = new Set();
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

  /** Fetches the tiles of one version and patches them in; resolves once they are drawn. */
  const patchTiles = async (version, tiles) => {
    const size = atlas.tile_size;
    const fetched = await Promise.all(tiles.map(async ([tx, ty]) => {
      const key = `${tx},${ty}`;
      const tile = await api.getTile(tx, ty, tileVersions.get(key) ?? 0);
      return { tx, ty, key, tile };
    }));
    for (const { tx, ty, key, tile } of fetched) {
      // A slower answer for an older version must not overwrite a newer tile.
      if (!tile.modified || tile.version < (tileVersions.get(key) ?? 0)) continue;
      tileVersions.set(key, tile.version);
      viewer?.patch(tx * size, ty * size, tile.image);
      atlasView.patch(tx * size, ty * size, tile.image);
      tile.image.close();
    }
    viewer?.render();
    atlasView.flash(tiles);
    page.version = Math.max(page.version, version);
    page.lastPatchedAt = performance.now();
    page.lastPatch = { version, tiles, at: page.lastPatchedAt };
    requestAnimationFrame(() => { page.lastFrameAt = performance.now(); });
  };

  const send = async (request) => {
    const answer = request().then((applied) => {
      if (applied.changed) handled.add(applied.version);
      return applied;
    });
    pending.add(answer);
    try {
      const applied = await answer;
      pending.delete(answer);
      // Ask for the tiles first: the panel can be updated while they are on their way.
      // Only tiles whose PNG changed: bounced light moves many tiles by less than one 8-bit step.
      const patched = applied.changed ? patchTiles(applied.version, applied.png_tiles ?? applied.dirty_tiles) : null;
      panel.showMessage('');
      showState(applied.state);
      panel.showChange({ version: applied.version, dirty: applied.dirty_tiles.length, recompositeMs: applied.recomposite_ms, own: true });
      await patched;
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

  // Change events, queued until the first full load is in place, then handled in order.
  let releaseQueue;
  let queue = new Promise((resolve) => { releaseQueue = resolve; });
  let lastEventVersion = null;
  const onChange = (change) => {
    lastEventVersion = Math.max(lastEventVersion ?? 0, change.version);
    queue = queue.then(async () => {
      if (change.version <= loadedVersion || handled.has(change.version)) return;
      // Our own change may be in flight: its answer lists the same tiles, so wait for it.
      await Promise.allSettled([...pending]);
      if (handled.has(change.version)) return;
      handled.add(change.version);
      panel.showChange({ version: change.version, dirty: change.tiles.length, recompositeMs: null, own: false });
      await Promise.all([patchTiles(change.version, change.png_tiles ?? change.tiles), api.getState().then(showState)]);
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
