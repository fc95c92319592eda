// The 3D view: the scene's meshes drawn with WebGL2, light-mapped, with an orbit camera
// (drag to orbit, wheel to zoom).
//
// The light map texture holds the server's own tone-mapped sRGB PNG tiles (at the server's
// exposure, `png_exposure` in /api/scene): the page never needs anything but those tiles,
// which the server has already encoded and cached. The shader undoes the tone curve (the same
// fitted ACES curve as src/encode/png_codec.rs), multiplies by the mesh's base colour and by
// the page's exposure (2^EV), and tone-maps again. An EV of 0 is the server's exposure; 8-bit
// tiles carry little detail in highlights the server already clipped, which is the price of
// never fetching anything but the cached tiles. Emissive meshes (area lights) add their own
// emission, scaled like the light map, while their light is on.

import { fitToDisplay, frameRequester } from './canvas.js';

const VERTEX = `#version 300 es
in vec3 a_position;
in vec3 a_normal;
in vec2 a_uv;
uniform mat4 u_view_projection;
uniform vec2 u_uv_scale;
out vec2 v_uv;
out vec3 v_normal;
void main() {
  v_uv = a_uv * u_uv_scale;
  v_normal = a_normal;
  gl_Position = u_view_projection * vec4(a_position, 1.0);
}`;

const FRAGMENT = `#version 300 es
precision highp float;
uniform sampler2D u_lightmap;
uniform vec3 u_base_color;
uniform vec3 u_emission;
uniform float u_exposure;
uniform bool u_lightmapped;
in vec2 v_uv;
in vec3 v_normal;
out vec4 o_color;

// y = x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14), as the server tone-maps PNGs.
vec3 tone(vec3 x) {
  x = clamp(x, 0.0, 1.0e4);
  return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

// The positive root of (2.43y - 2.51)x² + (0.59y - 0.03)x + 0.14y = 0.
vec3 untone(vec3 y) {
  y = clamp(y, 0.0, 0.999);
  vec3 a = 2.43 * y - 2.51;
  vec3 b = 0.59 * y - 0.03;
  vec3 c = 0.14 * y;
  return (-b - sqrt(b * b - 4.0 * a * c)) / (2.0 * a);
}

vec3 srgb(vec3 c) {
  return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

void main() {
  vec3 irradiance;
  if (u_lightmapped) {
    // The texture is SRGB8_ALPHA8: sampling decodes sRGB, leaving the tone-mapped value.
    irradiance = untone(texture(u_lightmap, v_uv).rgb);
  } else {
    // No light map yet: a little shading by normal so the shapes read.
    irradiance = vec3(0.25 + 0.2 * abs(normalize(v_normal).y));
  }
  vec3 color = irradiance * u_base_color * u_exposure + u_emission;
  o_color = vec4(srgb(tone(color)), 1.0);
}`;

function compile(gl, type, source) {
  const shader = gl.createShader(type);
  gl.shaderSource(shader, source);
  gl.compileShader(shader);
  if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
    throw new Error(`shader: ${gl.getShaderInfoLog(shader)}`);
  }
  return shader;
}

function program(gl) {
  const p = gl.createProgram();
  gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, VERTEX));
  gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`program: ${gl.getProgramInfoLog(p)}`);
  return p;
}

// ---- column-major 4×4 matrices, just what an orbit camera needs ----

function perspective(fovY, aspect, near, far) {
  const f = 1 / Math.tan(fovY / 2);
  const r = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * r, -1, 0, 0, 2 * far * near * r, 0];
}

function lookAt(eye, target, up) {
  const sub = (a, b) => a.map((v, i) => v - b[i]);
  const norm = (a) => { const l = Math.hypot(...a) || 1; return a.map((v) => v / l); };
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const z = norm(sub(eye, target));
  const x = norm(cross(up, z));
  const y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
}

function multiply(a, b) {
  const out = new Array(16).fill(0);
  for (let col = 0; col < 4; col++) {
    for (let row = 0; row < 4; row++) {
      for (let k = 0; k < 4; k++) out[col * 4 + row] += a[k * 4 + row] * b[col * 4 + k];
    }
  }
  return out;
}

export class Viewer {
  /**
   * `atlas` is /api/scene's atlas: the texture is tiles_x·T × tiles_y·T so that every tile,
   * edge tiles included, fits whole, and the UVs are scaled to the atlas part of it.
   */
  constructor(canvas, atlas) {
    const gl = canvas.getContext('webgl2', { antialias: true });
    if (!gl) throw new Error('this browser has no WebGL2');
    this.canvas = canvas;
    this.gl = gl;
    this.program = program(gl);
    this.meshes = [];
    this.hiddenObjects = new Set();
    this.lightSettings = new Map();
    this.exposure = 1;
    this.emissionScale = 0;
    this.hasLightmap = false;
    this.camera = { yaw: 0, pitch: 0.25, distance: 1, target: [0, 0, 0], extent: 1 };
    const width = atlas.tiles_x * atlas.tile_size;
    const height = atlas.tiles_y * atlas.tile_size;
    this.uvScale = [atlas.width / width, atlas.height / height];
    this.texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.texStorage2D(gl.TEXTURE_2D, 1, gl.SRGB8_ALPHA8, width, height);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
    const uniform = (name) => gl.getUniformLocation(this.program, name);
    this.uniforms = Object.fromEntries(
      ['u_view_projection', 'u_uv_scale', 'u_lightmap', 'u_base_color', 'u_emission', 'u_exposure', 'u_lightmapped']
        .map((name) => [name, uniform(name)]),
    );
    this.listen();
    new ResizeObserver(() => this.requestFrame()).observe(canvas);
  }

  /** Uploads the meshes of `parseGlb` and frames the camera on their bounds. */
  setScene({ meshes, bounds }) {
    const gl = this.gl;
    const attribute = (name, data, size) => {
      const location = gl.getAttribLocation(this.program, name);
      if (location < 0 || !data) return;
      const buffer = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buffer);
      gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, size, gl.FLOAT, false, 0, 0);
    };
    this.meshes = meshes.map((mesh) => {
      const vao = gl.createVertexArray();
      gl.bindVertexArray(vao);
      attribute('a_position', mesh.positions, 3);
      attribute('a_normal', mesh.normals, 3);
      attribute('a_uv', mesh.uv1, 2);
      let count = mesh.positions.length / 3;
      let indexType = null;
      if (mesh.indices) {
        const buffer = gl.createBuffer();
        gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, buffer);
        gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, mesh.indices, gl.STATIC_DRAW);
        count = mesh.indices.length;
        indexType = mesh.indices instanceof Uint16Array ? gl.UNSIGNED_SHORT : gl.UNSIGNED_INT;
      }
      gl.bindVertexArray(null);
      return { ...mesh, vao, count, indexType };
    });
    const center = bounds.min.map((v, i) => (v + bounds.max[i]) / 2);
    const extent = Math.hypot(...bounds.max.map((v, i) => v - bounds.min[i])) || 1;
    Object.assign(this.camera, { target: center, distance: extent * 1.1, extent });
    this.requestFrame();
  }

  /** The whole light map, once, at first load. */
  setLightmap(image) {
    this.patch(0, 0, image);
  }

  /** Writes one tile (or the whole atlas) into the texture at texel (x, y). */
  patch(x, y, image) {
    const gl = this.gl;
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.texSubImage2D(gl.TEXTURE_2D, 0, x, y, gl.RGBA, gl.UNSIGNED_BYTE, image);
    this.hasLightmap = true;
  }

  /** Which toggleable objects are hidden (their meshes are not drawn). */
  setObjectVisible(name, visible) {
    if (visible === !this.hiddenObjects.has(name)) return;
    if (visible) this.hiddenObjects.delete(name);
    else this.hiddenObjects.add(name);
    this.requestFrame();
  }

  /** An area light's setting, for its emitting mesh: `{on, intensity: [r, g, b]}`. */
  setLight(name, setting) {
    const old = this.lightSettings.get(name);
    this.lightSettings.set(name, setting);
    // Only an area light's emitting mesh shows its setting: redraw when it changed.
    const same = old && old.on === setting.on && old.intensity.every((c, i) => c === setting.intensity[i]);
    if (!same) this.requestFrame();
  }

  /** `ev` stops over the server's exposure; `pngExposure` scales emission like the tiles. */
  setExposure(ev, pngExposure) {
    this.exposure = 2 ** ev;
    // Irradiance E on an albedo-ρ surface is drawn as E·ρ; a surface of luminance L emits
    // like one lit by π·L.
    this.emissionScale = Math.PI * pngExposure;
    this.requestFrame();
  }

  listen() {
    const canvas = this.canvas;
    let drag = null;
    canvas.addEventListener('pointerdown', (event) => {
      drag = { x: event.clientX, y: event.clientY };
      canvas.setPointerCapture(event.pointerId);
    });
    canvas.addEventListener('pointermove', (event) => {
      if (!drag) return;
      const camera = this.camera;
      camera.yaw -= (event.clientX - drag.x) * 0.01;
      camera.pitch = Math.max(-1.5, Math.min(1.5, camera.pitch + (event.clientY - drag.y) * 0.01));
      drag = { x: event.clientX, y: event.clientY };
      this.requestFrame();
    });
    const end = () => { drag = null; };
    canvas.addEventListener('pointerup', end);
    canvas.addEventListener('pointercancel', end);
    canvas.addEventListener('wheel', (event) => {
      event.preventDefault();
      const camera = this.camera;
      camera.distance = Math.max(camera.extent * 0.05, Math.min(camera.extent * 10, camera.distance * Math.exp(event.deltaY * 0.001)));
      this.requestFrame();
    }, { passive: false });
  }

  requestFrame() {
    if (this.held) {
      this.frameHeld = true;
      return;
    }
    this.scheduleFrame ??= frameRequester(() => this.render());
    this.scheduleFrame();
  }

  /** Holds the frames asked for until `release`: a change's settings arrive before its light
   * map, and drawing them on their own would be a second draw of the view per change (on a
   * software renderer, one that the light map's answer waits behind). */
  hold() {
    this.held = true;
  }

  /** Ends a `hold`, asking for the frame held back, if any. */
  release() {
    this.held = false;
    if (this.frameHeld) {
      this.frameHeld = false;
      this.requestFrame();
    }
  }

  /** Draws now; everything else asks for a frame (`requestFrame`), one draw per frame at
   * most, and none while the page is in the background. */
  render() {
    const gl = this.gl;
    const canvas = this.canvas;
    const [width, height] = fitToDisplay(canvas);
    gl.viewport(0, 0, width, height);
    gl.clearColor(0.08, 0.08, 0.1, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    const { yaw, pitch, distance, target, extent } = this.camera;
    const eye = [
      target[0] + distance * Math.cos(pitch) * Math.sin(yaw),
      target[1] + distance * Math.sin(pitch),
      target[2] + distance * Math.cos(pitch) * Math.cos(yaw),
    ];
    const projection = perspective(0.9, width / height, extent * 0.01, extent * 20);
    const viewProjection = multiply(projection, lookAt(eye, target, [0, 1, 0]));
    const u = this.uniforms;
    gl.useProgram(this.program);
    gl.uniformMatrix4fv(u.u_view_projection, false, viewProjection);
    gl.uniform2fv(u.u_uv_scale, this.uvScale);
    gl.uniform1f(u.u_exposure, this.exposure);
    gl.uniform1i(u.u_lightmapped, this.hasLightmap ? 1 : 0);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, this.texture);
    gl.uniform1i(u.u_lightmap, 0);
    for (const mesh of this.meshes) {
      const object = mesh.extras.relight_object;
      if (object !== undefined && this.hiddenObjects.has(object)) continue;
      // Walls face inwards: culling their backs lets the camera look in from outside.
      if (mesh.doubleSided) gl.disable(gl.CULL_FACE);
      else gl.enable(gl.CULL_FACE);
      gl.uniform3fv(u.u_base_color, mesh.baseColor);
      const light = this.lightSettings.get(mesh.extras.relight_area_light);
      const strength = light && light.on ? this.emissionScale * this.exposure : 0;
      const intensity = light ? light.intensity : [0, 0, 0];
      gl.uniform3fv(u.u_emission, mesh.emission.map((e, i) => e * intensity[i] * strength));
      gl.bindVertexArray(mesh.vao);
      if (mesh.indexType !== null) gl.drawElements(gl.TRIANGLES, mesh.count, mesh.indexType, 0);
      else gl.drawArrays(gl.TRIANGLES, 0, mesh.count);
    }
    gl.bindVertexArray(null);
  }
}
