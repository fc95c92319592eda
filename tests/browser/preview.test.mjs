// The preview page in a real headless Chromium, against a running `relight serve`
// (RELIGHT_BASE_URL; tests/it/browser.rs bakes a small cornell, starts the server and runs this).
//
// Two pages are opened side by side. A light is switched off by clicking its checkbox in the
// first, and the test asserts that
//   1. the requests the first page made after the click were the PATCH and one GET of the
//      change bundle (GET /api/bundle?since=V&format=rgba, with If-None-Match), nothing else;
//   2. the atlas view's pixels (canvas readback) changed inside the tiles the PATCH answer
//      listed as re-sent (`png_tiles`) only, and are now exactly the server's whole light
//      map (fetched by a third, helper page);
//   3. the second page shows the same pixels and the light as off; and the other way round
//      when the second page switches it back on, after which both are within the PNG
//      tolerance (one 8-bit step) of the first light map.
// A bundle answer held back until after a newer change never paints over the newer tiles.
// It also checks that the 3D view holds every mesh of scene.glb and orbits and zooms.
// Then every light and object is toggled off and on from the first page, alone, to measure
// bytes sent per toggle (against the whole light map as PNG) and the time from click to tiles
// on screen.
// Screenshots go to tests/browser/artifacts/ (or RELIGHT_ARTIFACTS). RELIGHT_BROWSER_TILES=png
// opens the pages with ?tiles=png, so their bundles bring PNG files instead of raw pixels.

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { base, artifacts, SETTLE_MS, POLL, launchBrowser, serverLightmap } from './support.mjs';

let browser;
let context;
/** How the pages ask for a bundle's tiles: 'rgba' (the page's default) or 'png'. */
const TILES = process.env.RELIGHT_BROWSER_TILES === 'png' ? 'png' : 'rgba';

before(async () => {
  browser = await launchBrowser({ width: 1400, height: 760 });
  context = browser.context;
});

after(async () => {
  await browser?.close();
});

/** A page on the preview, ready, with its errors collected. */
async function openPreview(name) {
  const page = await context.newPage();
  page.errors = [];
  page.on('pageerror', (error) => page.errors.push(`${name}: ${error.message}`));
  page.on('console', (message) => {
    if (message.type() === 'error') page.errors.push(`${name} console: ${message.text()}`);
  });
  await page.goto(`${base}/${TILES === 'rgba' ? '' : `?tiles=${TILES}`}`);
  await page.waitForFunction(() => window.__relight?.ready === true || window.__relight?.errors.length > 0, null, POLL);
  assert.deepEqual(await page.evaluate(() => window.__relight.errors), [], `${name} failed to load`);
  return page;
}

/** The page's atlas canvas as RGBA bytes. */
async function readAtlas(page) {
  const encoded = await page.evaluate(() => {
    const pixels = window.__relight.readAtlas();
    let text = '';
    for (let at = 0; at < pixels.length; at += 0x8000) text += String.fromCharCode(...pixels.subarray(at, at + 0x8000));
    return btoa(text);
  });
  return Buffer.from(encoded, 'base64');
}

/** The `tx,ty` keys of the tiles in which two RGBA images differ. */
function changedTiles(before, after, atlas) {
  const tiles = new Set();
  for (let i = 0; i < before.length; i += 4) {
    if (before[i] !== after[i] || before[i + 1] !== after[i + 1] || before[i + 2] !== after[i + 2] || before[i + 3] !== after[i + 3]) {
      const texel = i / 4;
      const x = texel % atlas.width;
      const y = Math.floor(texel / atlas.width);
      tiles.add(`${Math.floor(x / atlas.tile_size)},${Math.floor(y / atlas.tile_size)}`);
    }
  }
  return tiles;
}

/** Records the requests `page` starts from now until `stop()`. */
function recordRequests(page) {
  const requests = [];
  const listener = (request) => requests.push(request);
  page.on('request', listener);
  return {
    requests,
    stop: () => page.off('request', listener),
  };
}

const describe = (request) => `${request.method()} ${new URL(request.url()).pathname}${new URL(request.url()).search}`;

/** Response body and header bytes of finished requests. */
async function bytesOf(requests) {
  let body = 0;
  let headers = 0;
  for (const request of requests) {
    await request.response();
    const sizes = await request.sizes();
    body += sizes.responseBodySize;
    headers += sizes.responseHeadersSize;
  }
  return { body, headers };
}

/**
 * Clicks `selector` on `page` and waits until the change is on screen there; answers the
 * PATCH's JSON, the requests made, and the page's click-to-patch times.
 */
async function clickAndFollow(page, selector) {
  // A page in the background gets its frames throttled: the clicked page is the one in front.
  await page.bringToFront();
  const recording = recordRequests(page);
  const answer = page.waitForResponse((response) => response.request().method() === 'PATCH');
  await page.locator(selector).click();
  const applied = await (await answer).json();
  assert.equal(applied.changed, true, `${selector}: the click changed nothing`);
  await page.waitForFunction((version) => window.__relight.version >= version, applied.version, POLL);
  await page.waitForFunction(() => window.__relight.lastFrameAt >= window.__relight.lastPatchedAt, null, POLL);
  const times = await page.evaluate(() => {
    const page = window.__relight;
    const since = (at) => (at == null ? NaN : at - page.lastInputAt);
    const steps = page.lastTimings ?? {};
    return {
      patched: page.lastPatchedAt - page.lastInputAt,
      frame: page.lastFrameAt - page.lastInputAt,
      answered: since(steps.answered),
      requested: since(steps.requested),
      responded: since(steps.responded),
      fetched: since(steps.fetched),
      decoded: since(steps.decoded),
      drawn: since(steps.drawn),
    };
  });
  return { applied, recording, times };
}

/** The requests a change should cost: its PATCH and one bundle since the version shown. */
function assertChangeRequests(requests, patchPath, what) {
  const described = requests.map(describe).sort();
  assert.equal(described.length, 2, `${what}: ${described.join(', ')}`);
  // The page asks for raw pixels, which need no decode, unless it was opened with ?tiles=png.
  const format = TILES === 'rgba' ? '&format=rgba' : '';
  assert.equal(described[0], `GET /api/bundle?since=${new URL(requests.find((r) => r.method() === 'GET').url()).searchParams.get('since')}${format}`, what);
  assert.equal(described[1], `PATCH ${patchPath}`, what);
  const bundle = requests.find((r) => r.method() === 'GET');
  assert.match(bundle.headers()['if-none-match'] ?? '', /^"[0-9a-f]+-\d+"$/, `${what}: the bundle request names the version it holds`);
}

/** The largest difference between two RGBA images, byte by byte. */
function largestDifference(a, b) {
  assert.equal(a.length, b.length);
  let largest = 0;
  for (let i = 0; i < a.length; i += 1) largest = Math.max(largest, Math.abs(a[i] - b[i]));
  return largest;
}

// The server's --png-tolerance, as /api/scene reports it.
let PNG_TOLERANCE = null;

test('the preview follows a light switched off, tile by tile, in both pages', async () => {
  const scene = await (await fetch(`${base}/api/scene`)).json();
  PNG_TOLERANCE = scene.png_tolerance;
  assert.ok(Number.isInteger(PNG_TOLERANCE), '/api/scene says the PNG tolerance');
  const atlas = scene.atlas;
  const lights = scene.lights.filter((light) => !light.static);
  assert.ok(lights.length > 0, 'the scene needs a light that can be switched');
  // A spot light touches the fewest tiles, so "only those tiles" says the most.
  const light = lights.find((l) => l.kind === 'spot') ?? lights[0];
  const checkbox = `#light-${light.name}-on`;

  const first = await openPreview('first page');
  const second = await openPreview('second page');
  const helper = await context.newPage();
  await helper.goto(`${base}/api/health`);

  assert.equal(await first.evaluate(() => window.__relight.meshCount), scene.meshes.length, 'the 3D view has every mesh of scene.glb');
  const before = await readAtlas(first);
  const initial = await serverLightmap(helper);
  assert.ok(before.equals(initial.pixels), 'the first load shows the server\'s light map');
  assert.ok((await readAtlas(second)).equals(before), 'both pages start alike');
  await first.screenshot({ path: path.join(artifacts, '1-first-page-loaded.png') });

  // Switch the light off from the first page.
  const { applied, recording, times } = await clickAndFollow(first, checkbox);
  await second.waitForFunction(
    ([version, selector]) => window.__relight.version >= version && !document.querySelector(selector).checked,
    [applied.version, checkbox],
    POLL,
  );
  await first.waitForTimeout(SETTLE_MS);
  recording.stop();
  const dirty = applied.png_tiles;
  const dirtyKeys = new Set(dirty.map(([tx, ty]) => `${tx},${ty}`));
  assert.ok(dirty.length > 0 && dirty.length < atlas.tiles_x * atlas.tiles_y,
    `switching ${light.name} off should re-send some tiles but not all (${dirty.length})`);

  // 1. Exactly the PATCH and one bundle.
  assertChangeRequests(recording.requests, `/api/lights/${encodeURIComponent(light.name)}`, 'the first page\'s requests after the click');
  const patch = recording.requests.find((r) => r.method() === 'PATCH');
  assert.deepEqual(JSON.parse(patch.postData()), { on: false });

  // 2. The atlas changed inside the dirty tiles only, and now is the server's light map.
  const afterPixels = await readAtlas(first);
  const changed = changedTiles(before, afterPixels, atlas);
  assert.ok(changed.size > 0, 'the atlas view did not change');
  const outside = [...changed].filter((key) => !dirtyKeys.has(key));
  assert.deepEqual(outside, [], 'pixels changed outside the dirty tiles');
  const now = await serverLightmap(helper);
  assert.equal(now.version, applied.version);
  assert.ok(afterPixels.equals(now.pixels), 'the atlas view is not the server\'s light map after the change');
  await first.screenshot({ path: path.join(artifacts, '2-first-page-light-off.png') });

  // 3. The second page followed.
  assert.ok((await readAtlas(second)).equals(afterPixels), 'the second page shows other pixels');
  await second.screenshot({ path: path.join(artifacts, '3-second-page-followed.png') });

  // ... and the first follows the second.
  const back = await clickAndFollow(second, checkbox);
  back.recording.stop();
  await first.waitForFunction(
    ([version, selector]) => window.__relight.version >= version && document.querySelector(selector).checked,
    [back.applied.version, checkbox],
    POLL,
  );
  const backPixels = await readAtlas(first);
  assert.ok(backPixels.equals((await serverLightmap(helper)).pixels), 'switched back on, the first page shows the server\'s light map');
  assert.ok((await readAtlas(second)).equals(backPixels), 'switched back on, both pages show the same');
  assert.ok(largestDifference(backPixels, before) <= PNG_TOLERANCE, 'switched back on, the first light map within the PNG tolerance');
  await first.screenshot({ path: path.join(artifacts, '4-first-page-light-back-on.png') });

  // The 3D view orbits on a drag and zooms on the wheel.
  await first.bringToFront();
  const viewer = first.locator('#viewer');
  const box = await viewer.boundingBox();
  const still = await viewer.screenshot();
  await first.mouse.move(box.x + box.width / 2, box.y + box.height / 2);
  await first.mouse.down();
  await first.mouse.move(box.x + box.width / 2 + 160, box.y + box.height / 2 + 40, { steps: 8 });
  await first.mouse.up();
  await first.waitForTimeout(100);
  const orbited = await viewer.screenshot({ path: path.join(artifacts, '5-first-page-orbited.png') });
  assert.ok(!orbited.equals(still), 'dragging did not orbit the 3D view');
  await first.mouse.wheel(0, -400);
  await first.waitForTimeout(100);
  const zoomed = await viewer.screenshot({ path: path.join(artifacts, '6-first-page-zoomed.png') });
  assert.ok(!zoomed.equals(orbited), 'the wheel did not zoom the 3D view');

  const whole = await fetch(`${base}/api/lightmap.png`);
  const wholeBytes = (await whole.arrayBuffer()).byteLength;
  const sent = await bytesOf(recording.requests);
  console.log(
    `figure: ${light.name} off: ${dirty.length}/${atlas.tiles_x * atlas.tiles_y} tiles dirty, ${recording.requests.length} requests, ` +
    `${sent.body} B of bodies (+${sent.headers} B headers) vs whole light map PNG ${wholeBytes} B ` +
    `(${(100 * sent.body / wholeBytes).toFixed(1)}%); click→tiles patched ${times.patched.toFixed(1)} ms, ` +
    `→next frame ${times.frame.toFixed(1)} ms; server recomposite ${applied.recomposite_ms.toFixed(2)} ms`,
  );

  // Figures for every control: off and on again, from the first page, with it the only page
  // open (what one user at one page waits for; the second page has shown that others follow).
  const secondErrors = [...second.errors];
  await second.close();
  const rows = [];
  const controls = [
    ...lights.map((l) => ({ what: `light ${l.name}`, selector: `#light-${l.name}-on` })),
    ...scene.objects.map((o) => ({ what: `object ${o.name}`, selector: `#object-${o.name}-visible` })),
  ];
  for (const { what, selector } of controls) {
    for (const step of ['off', 'on']) {
      const run = await clickAndFollow(first, selector);
      await first.waitForTimeout(SETTLE_MS);
      run.recording.stop();
      const patchPath = new URL(run.recording.requests.find((r) => r.method() === 'PATCH').url()).pathname;
      assertChangeRequests(run.recording.requests, patchPath, `${what} ${step}`);
      const bytes = await bytesOf(run.recording.requests);
      rows.push({ what, step, tiles: run.applied.dirty_tiles.length, ...bytes, ...run.times, recomposite: run.applied.recomposite_ms });
    }
  }
  await first.screenshot({ path: path.join(artifacts, '7-first-page-after-all-toggles.png') });
  const end = await readAtlas(first);
  assert.ok(end.equals((await serverLightmap(helper)).pixels), 'every control toggled off and on again: the server\'s light map');
  assert.ok(largestDifference(end, before) <= PNG_TOLERANCE, 'every control toggled off and on again: the first light map within the PNG tolerance');
  const median = (values) => [...values].sort((a, b) => a - b)[Math.floor(values.length / 2)];
  console.log(`figure: whole light map as PNG: ${wholeBytes} B (${atlas.width}×${atlas.height}, ${atlas.tiles_x * atlas.tiles_y} tiles of ${atlas.tile_size}²)`);
  for (const row of rows) {
    console.log(
      `figure: ${row.what.padEnd(16)} ${row.step.padEnd(3)} ${String(row.tiles).padStart(4)} tiles ${String(row.body).padStart(7)} B ` +
      `(${(100 * row.body / wholeBytes).toFixed(1).padStart(5)}% of the PNG) click→patched ${row.patched.toFixed(1).padStart(6)} ms ` +
      `→frame ${row.frame.toFixed(1).padStart(6)} ms recomposite ${row.recomposite.toFixed(2)} ms`,
    );
  }
  console.log(
    `figure: median over ${rows.length} toggles: ${median(rows.map((r) => r.body))} B per toggle vs ${wholeBytes} B whole PNG; ` +
    `click→tiles patched ${median(rows.map((r) => r.patched)).toFixed(1)} ms, →next frame ${median(rows.map((r) => r.frame)).toFixed(1)} ms`,
  );
  // Where the time goes, median of each step's end after the click.
  const step = (key) => median(rows.map((r) => r[key])).toFixed(1);
  console.log(
    `figure: median steps after the click: PATCH answered ${step('answered')} ms (server ${median(rows.map((r) => r.recomposite)).toFixed(1)} ms), ` +
    `bundle asked for ${step('requested')} ms, answered ${step('responded')} ms, fetched ${step('fetched')} ms, decoded ${step('decoded')} ms, tiles drawn ${step('drawn')} ms, next frame ${step('frame')} ms`,
  );
  fs.writeFileSync(path.join(artifacts, 'figures.json'), JSON.stringify({ wholeBytes, atlas, rows }, null, 2));

  assert.deepEqual([...first.errors, ...secondErrors], [], 'errors in the pages');
});

test('a bundle answered late never paints over a newer change', async () => {
  const scene = await (await fetch(`${base}/api/scene`)).json();
  const light = scene.lights.find((l) => !l.static);
  const page = await openPreview('late page');
  const helper = await context.newPage();
  await helper.goto(`${base}/api/health`);
  // Hold the first bundle answer back until a second change has been made and shown.
  let held = null;
  let release = null;
  const released = new Promise((resolve) => { release = resolve; });
  await page.route('**/api/bundle*', async (route) => {
    if (held !== null) return route.continue();
    // The answer as the server gave it at the first change's version, delivered late.
    const response = await route.fetch();
    held = response;
    await released;
    return route.fulfill({ response });
  });
  const checkbox = `#light-${light.name}-on`;
  await page.bringToFront();
  await page.locator(checkbox).click();
  while (held === null) await page.waitForTimeout(10);
  // A second change, made elsewhere while the first answer is held.
  const again = await (await fetch(`${base}/api/lights/${encodeURIComponent(light.name)}`, {
    method: 'PATCH', headers: { 'content-type': 'application/json' }, body: JSON.stringify({ on: true }),
  })).json();
  release();
  await page.waitForFunction((version) => window.__relight.version >= version, again.version, POLL);
  await page.waitForTimeout(SETTLE_MS);
  const shown = await readAtlas(page);
  const now = await serverLightmap(helper);
  assert.equal(now.version, again.version);
  assert.ok(shown.equals(now.pixels), 'the page shows the newest light map, not the held answer\'s');
  assert.deepEqual(page.errors, [], 'errors in the page');
  await page.close();
  await helper.close();
});

test('the page and its files are served, and unknown files are refused', async () => {
  const html = await fetch(`${base}/`);
  assert.equal(html.status, 200);
  assert.match(html.headers.get('content-type'), /text\/html/);
  assert.match(await html.text(), /<script type="module" src="\/web\/main.js">/);
  for (const file of ['main.js', 'api.js', 'viewer.js', 'atlas.js', 'panel.js', 'glb.js', 'style.css']) {
    const response = await fetch(`${base}/web/${file}`);
    assert.equal(response.status, 200, file);
  }
  const missing = await fetch(`${base}/web/nothing.js`);
  assert.equal(missing.status, 404);
  assert.match((await missing.json()).error, /nothing\.js/);
  const glb = await fetch(`${base}/api/scene.glb`);
  assert.equal(glb.status, 200);
  assert.equal(glb.headers.get('content-type'), 'model/gltf-binary');
  const bytes = new Uint8Array(await glb.arrayBuffer());
  assert.equal(new TextDecoder().decode(bytes.subarray(0, 4)), 'glTF');
});
