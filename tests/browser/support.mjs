// What the browser test files share: the server they run against, headless Chromium on
// SwiftShader, and the server's light map decoded as the pages decode it.

import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

export const base = process.env.RELIGHT_BASE_URL;
export const artifacts = process.env.RELIGHT_ARTIFACTS ?? path.join(path.dirname(fileURLToPath(import.meta.url)), 'artifacts');
// Settle time after an update, so that a stray extra request would be seen.
export const SETTLE_MS = 400;
// Poll on a timer: frame-driven polling stalls in a page that is not in front.
export const POLL = { polling: 10 };

/** A headless Chromium context of `viewport`; `close()` ends it and removes its profile. */
export async function launchBrowser(viewport) {
  assert.ok(base, 'set RELIGHT_BASE_URL to the address of a running `relight serve`');
  fs.mkdirSync(artifacts, { recursive: true });
  const userDataDir = fs.mkdtempSync(path.join(os.tmpdir(), 'relight-chromium-'));
  const context = await chromium.launchPersistentContext(userDataDir, {
    executablePath: process.env.RELIGHT_CHROMIUM ?? '/usr/bin/chromium',
    headless: true,
    viewport,
    args: [
      '--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
      '--disable-background-networking', '--disable-component-update', '--disable-sync',
      // WebGL2 without a GPU: ANGLE on SwiftShader.
      '--use-angle=swiftshader', '--enable-unsafe-swiftshader',
    ],
  });
  return {
    context,
    close: async () => {
      await context.close();
      fs.rmSync(userDataDir, { recursive: true, force: true });
    },
  };
}

/** The server's whole light map PNG, decoded as the pages decode tiles, and its version. */
export async function serverLightmap(page) {
  const { encoded, version } = await page.evaluate(async () => {
    const response = await fetch('/api/lightmap.png', { cache: 'no-store' });
    const image = await createImageBitmap(await response.blob(), { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
    const canvas = new OffscreenCanvas(image.width, image.height);
    const context2d = canvas.getContext('2d');
    context2d.drawImage(image, 0, 0);
    const pixels = context2d.getImageData(0, 0, image.width, image.height).data;
    let text = '';
    for (let at = 0; at < pixels.length; at += 0x8000) text += String.fromCharCode(...pixels.subarray(at, at + 0x8000));
    return { encoded: btoa(text), version: Number(response.headers.get('x-relight-version')) };
  });
  return { pixels: Buffer.from(encoded, 'base64'), version };
}
