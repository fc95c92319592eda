// The control panel: every light (on/off, intensity, colour; static lights shown but
// disabled) and every toggleable object (visible), and the status of the last change.
//
// A light's intensity in the API is an RGB multiplier. The panel shows it as a strength (the
// slider, the largest channel) times a colour (the picker, the channels divided by the
// strength, written as hex with each channel × 255, no sRGB curve: white is (1, 1, 1)).
// Controls send the same requests a script would, through the `send` callbacks.

const MAX_STRENGTH = 4;

function element(tag, attributes = {}, children = []) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attributes)) {
    if (key === 'text') node.textContent = value;
    else if (key === 'dataset') Object.assign(node.dataset, value);
    else if (value !== false && value !== undefined) node.setAttribute(key, value === true ? '' : value);
  }
  node.append(...children);
  return node;
}

function split(intensity) {
  const strength = Math.max(...intensity);
  const color = strength > 0 ? intensity.map((c) => c / strength) : [1, 1, 1];
  return { strength, color };
}

function toHex(color) {
  return `#${color.map((c) => Math.round(Math.max(0, Math.min(1, c)) * 255).toString(16).padStart(2, '0')).join('')}`;
}

function fromHex(hex) {
  return [1, 3, 5].map((at) => parseInt(hex.slice(at, at + 2), 16) / 255);
}

/** Sends at most one request per control at a time; the newest value wins. */
function coalesce(send) {
  let busy = false;
  let queued = null;
  const run = async (value) => {
    busy = true;
    try {
      await send(value);
    } finally {
      busy = false;
      if (queued !== null) {
        const next = queued;
        queued = null;
        run(next);
      }
    }
  };
  return (value) => {
    if (busy) queued = value;
    else run(value);
  };
}

export class Panel {
  /**
   * `scene` is /api/scene; `send.light(name, change)` and `send.object(name, change)` make
   * the change (they return a promise and report their own errors).
   */
  constructor(root, scene, send) {
    this.controls = new Map();
    this.status = document.getElementById('change-status');
    this.message = root.querySelector('#message');
    const lights = root.querySelector('#lights');
    for (const light of scene.lights) lights.append(this.lightRow(light, send));
    const objects = root.querySelector('#objects');
    for (const object of scene.objects) objects.append(this.objectRow(object, send));
    if (scene.objects.length === 0) objects.append(element('p', { class: 'note', text: 'no toggleable objects' }));
  }

  lightRow(light, send) {
    const disabled = light.static;
    const id = `light-${light.name}`;
    const { strength, color } = split(light.intensity);
    const on = element('input', { type: 'checkbox', id: `${id}-on`, checked: light.on, disabled, dataset: { light: light.name, field: 'on' } });
    const slider = element('input', {
      type: 'range', min: 0, max: MAX_STRENGTH, step: 0.05, value: strength, disabled,
      'aria-label': `${light.name} intensity`, dataset: { light: light.name, field: 'intensity' },
    });
    const picker = element('input', { type: 'color', value: toHex(color), disabled, 'aria-label': `${light.name} colour`, dataset: { light: light.name, field: 'color' } });
    const readout = element('output', { text: strength.toFixed(2) });
    const intensity = () => fromHex(picker.value).map((c) => c * Number(slider.value));
    const sendIntensity = coalesce((value) => send.light(light.name, { intensity: value }));
    if (!disabled) {
      on.addEventListener('change', (event) => {
        window.__relight.lastInputAt = event.timeStamp;
        send.light(light.name, { on: on.checked });
      });
      slider.addEventListener('input', (event) => {
        window.__relight.lastInputAt = event.timeStamp;
        readout.textContent = Number(slider.value).toFixed(2);
        sendIntensity(intensity());
      });
      picker.addEventListener('input', (event) => {
        window.__relight.lastInputAt = event.timeStamp;
        sendIntensity(intensity());
      });
    }
    this.controls.set(`light:${light.name}`, { on, slider, picker, readout });
    const kind = light.static ? `${light.kind}, static` : light.kind;
    return element('div', { class: disabled ? 'row disabled' : 'row', title: disabled ? 'a static light: nobody can change it' : '' }, [
      element('label', { for: `${id}-on`, class: 'name' }, [on, ` ${light.name} `, element('span', { class: 'kind', text: kind })]),
      element('div', { class: 'controls' }, [slider, readout, picker]),
    ]);
  }

  objectRow(object, send) {
    const id = `object-${object.name}`;
    const visible = element('input', { type: 'checkbox', id: `${id}-visible`, checked: object.visible, dataset: { object: object.name, field: 'visible' } });
    visible.addEventListener('change', (event) => {
      window.__relight.lastInputAt = event.timeStamp;
      send.object(object.name, { visible: visible.checked });
    });
    this.controls.set(`object:${object.name}`, { visible });
    return element('div', { class: 'row' }, [
      element('label', { for: `${id}-visible`, class: 'name' }, [visible, ` ${object.name}`]),
    ]);
  }

  /** Shows a state (`/api/state`'s shape; static lights are not in it and keep theirs). */
  showState(state) {
    for (const [name, setting] of Object.entries(state.lights)) {
      const controls = this.controls.get(`light:${name}`);
      if (!controls) continue;
      const { strength, color } = split(setting.intensity);
      controls.on.checked = setting.on;
      // Leave a control the user is dragging alone.
      if (document.activeElement !== controls.slider) {
        controls.slider.value = strength;
        controls.readout.textContent = strength.toFixed(2);
      }
      if (document.activeElement !== controls.picker && strength > 0) controls.picker.value = toHex(color);
    }
    for (const [name, setting] of Object.entries(state.objects)) {
      const controls = this.controls.get(`object:${name}`);
      if (controls) controls.visible.checked = setting.visible;
    }
  }

  /** The last change: version, dirty tiles, recomposite time (known for this page's own). */
  showChange({ version, dirty, recompositeMs, own }) {
    const time = recompositeMs === null ? 'made elsewhere' : `recomposite ${recompositeMs.toFixed(2)} ms`;
    this.status.textContent = `version ${version} · ${dirty} dirty tile${dirty === 1 ? '' : 's'} · ${time}`;
    this.status.dataset.own = own ? 'true' : 'false';
  }

  showMessage(text, isError = false) {
    this.message.textContent = text;
    this.message.classList.toggle('error', isError);
  }
}
