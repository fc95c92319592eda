// The flat atlas view: the light map exactly as the server's PNG tiles hold it (one canvas
// pixel per texel, scaled up by CSS), and over it a second canvas with the tile grid, on
// which the tiles of the last update flash. The light map canvas holds nothing but the
// tiles, so reading it back gives the page's copy of the light map.

import { fitToDisplay, frameRequester } from './canvas.js';

const FLASH_MS = 1200;

export class AtlasView {
  constructor(mapCanvas, overlayCanvas, atlas) {
    this.atlas = atlas;
    mapCanvas.width = atlas.width;
    mapCanvas.height = atlas.height;
    this.map = mapCanvas.getContext('2d', { willReadFrequently: true });
    this.map.imageSmoothingEnabled = false;
    this.overlay = overlayCanvas;
    this.flashes = [];
    new ResizeObserver(() => this.drawOverlay()).observe(overlayCanvas);
  }

  /** The whole light map, once, at first load. */
  setLightmap(image) {
    this.map.clearRect(0, 0, this.atlas.width, this.atlas.height);
    this.map.drawImage(image, 0, 0);
  }

  /** Replaces the texels of one tile (texels with alpha 0 must not keep the old ones): an
   * ImageData is put as it is, an image drawn on the cleared rectangle. */
  patch(x, y, image) {
    if (image instanceof ImageData) {
      this.map.putImageData(image, x, y);
      return;
    }
    const size = this.atlas.tile_size;
    this.map.clearRect(x, y, size, size);
    this.map.drawImage(image, x, y);
  }

  /** Highlights these `[tx, ty]` tiles for FLASH_MS: drawn once and cleared once (an
   * animated fade would redraw the page every frame, which costs a software-rendered
   * browser as much as the change itself). */
  flash(tiles) {
    if (tiles.length === 0) return;
    const start = performance.now();
    for (const [tx, ty] of tiles) this.flashes.push({ tx, ty, start });
    this.requestFrame();
    setTimeout(() => this.requestFrame(), FLASH_MS + 1);
  }

  /** RGBA bytes of the light map as the page holds it. */
  pixels() {
    return this.map.getImageData(0, 0, this.atlas.width, this.atlas.height).data;
  }

  requestFrame() {
    this.scheduleFrame ??= frameRequester(() => this.drawOverlay());
    this.scheduleFrame();
  }

  drawOverlay() {
    const canvas = this.overlay;
    const [width, height] = fitToDisplay(canvas);
    const context = canvas.getContext('2d');
    const { width: atlasWidth, height: atlasHeight, tile_size: size, tiles_x: tilesX, tiles_y: tilesY } = this.atlas;
    const sx = width / atlasWidth;
    const sy = height / atlasHeight;
    context.clearRect(0, 0, width, height);
    const now = performance.now();
    this.flashes = this.flashes.filter((f) => now - f.start < FLASH_MS);
    context.fillStyle = 'rgba(255, 196, 0, 0.45)';
    for (const { tx, ty } of this.flashes) {
      context.fillRect(tx * size * sx, ty * size * sy, size * sx, size * sy);
    }
    context.strokeStyle = 'rgba(120, 200, 255, 0.45)';
    context.lineWidth = 1;
    context.beginPath();
    for (let tx = 0; tx <= tilesX; tx++) {
      const x = Math.min(tx * size, atlasWidth) * sx;
      context.moveTo(Math.round(x) + 0.5, 0);
      context.lineTo(Math.round(x) + 0.5, height);
    }
    for (let ty = 0; ty <= tilesY; ty++) {
      const y = Math.min(ty * size, atlasHeight) * sy;
      context.moveTo(0, Math.round(y) + 0.5);
      context.lineTo(width, Math.round(y) + 0.5);
    }
    context.stroke();
  }
}
