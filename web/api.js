// Thin wrappers over the HTTP API of `relight serve` (see src/server/routes.rs for every
// route). Every function either returns what the API answered or throws an ApiError that
// carries the server's {"error": "..."} message.

export class ApiError extends Error {
  constructor(status, message) {
    super(message);
    this.status = status;
  }
}

async function failure(response) {
  let message = `${response.status} ${response.statusText}`;
  try {
    const body = await response.json();
    if (body && typeof body.error === 'string') message = body.error;
  } catch {
    // Not JSON: keep the status line.
  }
  return new ApiError(response.status, message);
}

async function json(path, options = {}) {
  const response = await fetch(path, { cache: 'no-store', ...options });
  if (!response.ok) throw await failure(response);
  return response.json();
}

function send(method, path, body) {
  return json(path, {
    method,
    headers: { 'content-type': 'application/json' },
    body: JSON.stringify(body),
  });
}

/** GET /api/scene: atlas, lights, objects, meshes, version. */
export const getScene = () => json('/api/scene');

/** GET /api/state: `{version, lights: {name: {on, intensity}}, objects: {name: {visible}}}`. */
export const getState = () => json('/api/state');

/** GET /api/changes?since=V: `{version, tiles, png_tiles, complete_reload}`. */
export const getChanges = (since) => json(`/api/changes?since=${since}`);

/** PATCH /api/lights/{name} with `{on?, intensity?}`: `{version, dirty_tiles, png_tiles, recomposite_ms, state}`. */
export const patchLight = (name, change) => send('PATCH', `/api/lights/${encodeURIComponent(name)}`, change);

/** PATCH /api/objects/{name} with `{visible}`. */
export const patchObject = (name, change) => send('PATCH', `/api/objects/${encodeURIComponent(name)}`, change);

/** GET /api/scene.glb: the geometry, or `{error}` when the server has none (404). */
export async function getSceneGlb() {
  const response = await fetch('/api/scene.glb', { cache: 'no-store' });
  if (!response.ok) throw await failure(response);
  return response.arrayBuffer();
}

/** Decodes PNG bytes without colour conversion or premultiplication (the bytes are data). */
function decode(blob) {
  return createImageBitmap(blob, { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
}

/** GET /api/lightmap.png: the whole atlas at the server's exposure, and the version it is at. */
export async function getLightmap() {
  const response = await fetch('/api/lightmap.png', { cache: 'no-store' });
  if (!response.ok) throw await failure(response);
  const version = Number(response.headers.get('x-relight-version') ?? 0);
  return { version, epoch: contentEpoch(response), image: await decode(await response.blob()) };
}

/** The content version in an ETag `"EPOCH-V"` (0 when there is none). */
export function contentVersion(response) {
  const tag = (response.headers.get('etag') ?? '').replace(/^W\//, '').replaceAll('"', '');
  const number = Number(tag.slice(tag.lastIndexOf('-') + 1));
  return Number.isSafeInteger(number) ? number : 0;
}

/** The epoch in an ETag `"EPOCH-V"` ('' when there is none). */
export function contentEpoch(response) {
  const tag = (response.headers.get('etag') ?? '').replace(/^W\//, '').replaceAll('"', '');
  return tag.includes('-') ? tag.slice(0, tag.lastIndexOf('-')) : '';
}

/**
 * GET /api/tiles/{tx}/{ty}.png, with `If-None-Match` when the page already holds content
 * version `held`. Answers `{modified: false}` on 304, else `{modified: true, version, image}`
 * where `version` is the tile's content version (its ETag).
 */
export async function getTile(tx, ty, held, epoch) {
  const headers = held > 0 && epoch ? { 'if-none-match': `"${epoch}-${held}"` } : {};
  const response = await fetch(`/api/tiles/${tx}/${ty}.png`, { cache: 'no-store', headers });
  if (response.status === 304) return { modified: false, version: held };
  if (!response.ok) throw await failure(response);
  return { modified: true, version: contentVersion(response), image: await decode(await response.blob()) };
}

/**
 * GET /api/bundle?since=V: every tile whose PNG changed after version `since`, in one
 * response (docs/protocol.md), with `If-None-Match: "EPOCH-since"` when the page knows the
 * server's epoch. `format` 'rgba' asks for the tiles' raw pixels, which need no decode (each
 * tile's `image` is then an ImageData), 'png' (the default) for PNG files (ImageBitmaps).
 * Answers `{version, whole, tiles: [{tx, ty, version, image}]}`, where `whole` is the whole
 * light map's image (an ImageBitmap) when the server sent it instead of tiles (else null),
 * and `requestedAt`, `respondedAt`, `fetchedAt` when it was asked for, answered and its body
 * had arrived (performance.now()); on 304, `{version: since, whole: null, tiles: []}`.
 */
export async function getBundle(since, epoch, format = 'png') {
  const headers = epoch ? { 'if-none-match': `"${epoch}-${since}"` } : {};
  const requestedAt = performance.now();
  const query = format === 'png' ? '' : `&format=${format}`;
  const response = await fetch(`/api/bundle?since=${since}${query}`, { cache: 'no-store', headers });
  const respondedAt = performance.now();
  if (response.status === 304) return { version: since, whole: null, tiles: [], requestedAt, respondedAt, fetchedAt: respondedAt };
  if (!response.ok) throw await failure(response);
  const body = await response.arrayBuffer();
  const fetchedAt = performance.now();
  const view = new DataView(body);
  const magic = new TextDecoder().decode(new Uint8Array(body, 0, 4));
  if (magic !== 'RLB1') throw new ApiError(response.status, `not a tile bundle (starts ${JSON.stringify(magic)})`);
  const headerLength = view.getUint32(4, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(body, 8, headerLength)));
  const start = 8 + headerLength;
  const part = ({ offset, length }) => new Blob([new Uint8Array(body, start + offset, length)], { type: 'image/png' });
  const size = header.tile_size;
  const pixels = ({ offset, length }) => new ImageData(new Uint8ClampedArray(body, start + offset, length), size, size);
  const whole = header.whole ? await decode(part(header.whole)) : null;
  const tiles = await Promise.all(header.tiles.map(async (tile) => ({
    tx: tile.tx,
    ty: tile.ty,
    version: tile.png_version,
    image: header.format === 'rgba' ? pixels(tile) : await decode(part(tile)),
  })));
  return { version: header.version, whole, tiles, requestedAt, respondedAt, fetchedAt };
}

/**
 * Follows GET /api/events. `onHello(version)` on every (re)connection, `onChange({version,
 * tiles, complete_reload})` per change, `onTrouble(text)` when the stream drops (EventSource
 * reconnects by itself).
 */
export function followEvents({ onHello, onChange, onTrouble }) {
  const source = new EventSource('/api/events');
  source.addEventListener('hello', (event) => onHello(JSON.parse(event.data).version));
  source.addEventListener('change', (event) => onChange(JSON.parse(event.data)));
  source.addEventListener('error', () => onTrouble('the change feed dropped; reconnecting…'));
  return source;
}
