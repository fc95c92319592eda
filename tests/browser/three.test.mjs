// The three.js example page (/examples/three/) in headless Chromium, against the running
// `relight serve` of tests/it/browser.rs (RELIGHT_BASE_URL). It must load three.js from the
// server (npm package, same origin), light-map every mesh of /api/scene.glb on TEXCOORD_1,
// start from the server's light map, and follow a change with its PATCH and one bundle
// (If-None-Match), its own and another page's, ending on the server's light map exactly.
// The state is left as it was found (the files of this directory share one server and run
// one after another).

import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { base, artifacts, SETTLE_MS, POLL, launchBrowser, serverLightmap } from './support.mjs';

let browser;
let context;

before(async () => {
  browser = await launchBrowser({ width: 1100, height: 700 });
  context = browser.context;
});

after(async () => {
  await browser?.close();
});

async function openExample(name) {
  const page = await context.newPage();
  page.errors = [];
  page.requested = [];
  page.on('pageerror', (error) => page.errors.push(`${name}: ${error.message}`));
  page.on('console', (message) => {
    if (message.type() === 'error') page.errors.push(`${name} console: ${message.text()}`);
  });
  page.on('request', (request) => page.requested.push(new URL(request.url()).pathname));
  await page.goto(`${base}/examples/three/`);
  await page.waitForFunction(() => window.__three?.ready === true || window.__three?.errors.length > 0, null, POLL);
  assert.deepEqual(await page.evaluate(() => window.__three.errors), [], `${name} failed to load`);
  return page;
}

/** The page's copy of the light map, RGBA bytes. */
async function pagePixels(page) {
  const encoded = await page.evaluate(() => {
    const pixels = window.__three.pixels();
    let text = '';
    for (let at = 0; at < pixels.length; at += 0x8000) text += String.fromCharCode(...pixels.subarray(at, at + 0x8000));
    return btoa(text);
  });
  return Buffer.from(encoded, 'base64');
}

/** The server's light map PNG, decoded as the page decodes it. */
async function serverPixels(page) {
  return (await serverLightmap(page)).pixels;
}

/** How many distinct colours a screenshot of the 3D view has (a blank view has one). */
async function viewColours(page) {
  const shot = await page.locator('#view').screenshot();
  return { shot, colours: await page.evaluate(async (png) => {
    const bytes = Uint8Array.from(atob(png), (c) => c.charCodeAt(0));
    const image = await createImageBitmap(new Blob([bytes], { type: 'image/png' }));
    const canvas = new OffscreenCanvas(image.width, image.height);
    const context2d = canvas.getContext('2d');
    context2d.drawImage(image, 0, 0);
    const pixels = context2d.getImageData(0, 0, image.width, image.height).data;
    const seen = new Set();
    for (let i = 0; i < pixels.length; i += 4 * 7) seen.add((pixels[i] << 16) | (pixels[i + 1] << 8) | pixels[i + 2]);
    return seen.size;
  }, shot.toString('base64')) };
}

test('the three.js example light-maps the scene and follows changes with one bundle each', async () => {
  const scene = await (await fetch(`${base}/api/scene`)).json();
  const light = scene.lights.find((l) => !l.static && l.kind === 'spot') ?? scene.lights.find((l) => !l.static);
  assert.ok(light, 'the scene needs a light that can be switched');
  const checkbox = `#light-${light.name}-on`;

  const first = await openExample('first three page');
  const second = await openExample('second three page');
  const loaded = await first.evaluate(() => ({ meshes: window.__three.meshes, lightMapped: window.__three.lightMapped }));
  assert.ok(loaded.meshes > 0, 'scene.glb has meshes');
  assert.equal(loaded.lightMapped, loaded.meshes, 'every mesh has TEXCOORD_1 (three: uv1) for its light map');
  assert.ok(first.requested.some((p) => p === '/examples/three/vendor/build/three.module.js'), 'three.js came from this server');
  assert.ok(first.requested.some((p) => p.startsWith('/examples/three/vendor/examples/jsm/loaders/GLTFLoader')), 'GLTFLoader came from this server');
  assert.ok((await pagePixels(first)).equals(await serverPixels(first)), 'the page starts on the server\'s light map');
  const before = await viewColours(first);
  assert.ok(before.colours > 20, `the 3D view shows the scene (${before.colours} colours)`);
  fs.writeFileSync(path.join(artifacts, 'three-1-loaded.png'), before.shot);

  // Switch the light off in the first page: its PATCH and one bundle, nothing else.
  const requests = [];
  const listener = (request) => requests.push(request);
  await first.bringToFront();
  first.on('request', listener);
  const answer = first.waitForResponse((response) => response.request().method() === 'PATCH');
  await first.locator(checkbox).click();
  const applied = await (await answer).json();
  assert.equal(applied.changed, true);
  await first.waitForFunction((version) => window.__three.version >= version, applied.version, POLL);
  await first.waitForTimeout(SETTLE_MS);
  first.off('request', listener);
  const described = requests.map((r) => `${r.method()} ${new URL(r.url()).pathname}`).sort();
  assert.deepEqual(described, ['GET /api/bundle', `PATCH /api/lights/${light.name}`], described.join(', '));
  const bundle = requests.find((r) => r.method() === 'GET');
  assert.match(bundle.headers()['if-none-match'] ?? '', /^"[0-9a-f]+-\d+"$/, 'the bundle request names the version the page holds');
  const server = await serverPixels(first);
  assert.ok((await pagePixels(first)).equals(server), 'after the change: the server\'s light map');
  const after = await viewColours(first);
  assert.ok(!after.shot.equals(before.shot), 'the 3D view changed with the light');
  fs.writeFileSync(path.join(artifacts, 'three-2-light-off.png'), after.shot);

  // The second page follows the change it did not make, from the event stream.
  await second.waitForFunction(
    ([version, selector]) => window.__three.version >= version && !document.querySelector(selector).checked,
    [applied.version, checkbox],
    POLL,
  );
  assert.ok((await pagePixels(second)).equals(server), 'the other page shows the same light map');

  // And back on, from the second page.
  await second.bringToFront();
  const backAnswer = second.waitForResponse((response) => response.request().method() === 'PATCH');
  await second.locator(checkbox).click();
  const back = await (await backAnswer).json();
  await first.waitForFunction((version) => window.__three.version >= version, back.version, POLL);
  await second.waitForFunction((version) => window.__three.version >= version, back.version, POLL);
  const restored = await serverPixels(first);
  assert.ok((await pagePixels(first)).equals(restored) && (await pagePixels(second)).equals(restored), 'both pages on the server\'s light map');
  assert.deepEqual([...first.errors, ...second.errors], [], 'errors in the pages');
});

test('three.js files are served from its package, and nothing else is', async () => {
  const module = await fetch(`${base}/examples/three/vendor/build/three.module.js`);
  assert.equal(module.status, 200);
  assert.match(module.headers.get('content-type'), /javascript/);
  for (const refused of ['package.json', 'build/three.cjs', '..%2Fpackage.json', 'build/%2E%2E/package.json', 'src/Three.js']) {
    const response = await fetch(`${base}/examples/three/vendor/${refused}`);
    assert.equal(response.status, 404, refused);
    assert.match((await response.json()).error, /three\.js/, refused);
  }
  assert.equal((await fetch(`${base}/examples/three/nothing.js`)).status, 404);
});
