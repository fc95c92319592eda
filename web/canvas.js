// Canvas helpers shared by the 3D view and the atlas view: keeping a canvas's backing store at
// the size it is shown at (device pixels), and coalescing redraw requests into one frame.

/** Resizes `canvas` to its displayed size in device pixels; returns [width, height]. */
export function fitToDisplay(canvas) {
  const scale = window.devicePixelRatio || 1;
  const width = Math.max(1, Math.round(canvas.clientWidth * scale));
  const height = Math.max(1, Math.round(canvas.clientHeight * scale));
  if (canvas.width !== width || canvas.height !== height) {
    canvas.width = width;
    canvas.height = height;
  }
  return [width, height];
}

/** A function that asks for `draw` on the next animation frame, at most once per frame. */
export function frameRequester(draw) {
  let requested = false;
  return () => {
    if (requested) return;
    requested = true;
    requestAnimationFrame(() => {
      requested = false;
      draw();
    });
  };
}
