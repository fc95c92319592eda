"""The bake's shadow rays traced by Embree: how fast a well-tuned CPU tracer answers the
same occlusion queries on the same geometry as relight's `static_only` (benches/rays.rs).

Reads a dump of benches/rays.rs (`RELIGHT_DUMP_RAYS=DIR cargo bench --bench rays -- --test
shadow_rays`; the files are described in that bench's module doc), builds one Embree scene
of the static triangles, and times `rtcOccluded1` (embreex's `run(..., query='OCCLUDED')`,
tnear 0, tfar = the ray's tmax) over the whole ray set: best of --reps runs, rays per second.
Before timing, it checks Embree's answers against relight's (`static_blocked.npy`) ray by
ray and prints how many differ.

Also printed, to read the figure by:
- `robust`: embreex builds scenes with RTC_SCENE_FLAG_ROBUST (watertight, a little slower)
  by default; both settings are timed.
- `empty scene`: the same loop over a scene with no geometry: what embreex's per-ray Python
  side (a Cython loop filling one RTCRay per call) and the call cost by themselves, a lower
  bound of the overhead included in Embree's figure.
- `--all-geometry`: the static and toggleable triangles in one scene, checked against
  `any_blocked.npy` (a plain any-hit query; relight's bake asks more of the toggleable
  objects, every one a ray passes, so this is not its `texel_batches`).
- `--processes 2`: the ray set split in two halves, one process each (embreex holds the GIL
  while it traces), both started together per repetition; the figure is all rays over the
  slower half's time.

embree_occluded.c beside this script times the same queries from C, without embreex's
per-ray loop. Neither is part of `cargo test` or .ci/run. Set-up:

    python3 -m venv VENV && VENV/bin/pip install numpy embreex
    VENV/bin/python benches/rays/embree.py DIR/cornell_area [--reps 7] [--processes 2]
"""

import argparse
import multiprocessing
import os
import sys
import time

import numpy as np
from embreex import mesh_construction, rtcore_scene


def load(folder):
    """The dumped arrays of one scene, by name."""
    names = [
        "rays",
        "static_triangles",
        "toggleable_triangles",
        "static_blocked",
        "any_blocked",
    ]
    arrays = {name: np.load(os.path.join(folder, name + ".npy")) for name in names}
    rays = arrays["rays"]
    if rays.ndim != 2 or rays.shape[1] != 8 or rays.dtype != np.float32:
        sys.exit(f"{folder}/rays.npy: expected f32 (N, 8), found {rays.dtype} {rays.shape}")
    if np.any(rays[:, 6] != 0.0):
        # embreex starts every ray at tnear = 0.
        sys.exit(f"{folder}/rays.npy: rays with tmin ≠ 0, which embreex cannot trace")
    return arrays


def build(triangles, robust):
    """An Embree scene of `triangles` (f32, (T, 9)); none: an empty scene."""
    scene = rtcore_scene.EmbreeScene(robust=robust)
    if len(triangles):
        mesh_construction.TriangleMesh(scene, np.ascontiguousarray(triangles.reshape(-1, 3, 3)))
    return scene


def split(rays):
    """Origins, directions and tfar as the contiguous arrays embreex reads."""
    origins = np.ascontiguousarray(rays[:, 0:3])
    directions = np.ascontiguousarray(rays[:, 3:6])
    tfar = np.ascontiguousarray(rays[:, 7])
    return origins, directions, tfar


def occluded(scene, origins, directions, tfar):
    """Per ray, whether the scene blocks it (embreex: 0 blocked, -1 not)."""
    return scene.run(origins, directions, tfar.copy(), query="OCCLUDED") == 0


def best_time(scene, origins, directions, tfar, reps):
    """The shortest and the median of `reps` timed passes over all rays, seconds (one pass
    first untimed, which also commits, i.e. builds, the scene)."""
    occluded(scene, origins, directions, tfar)
    times = []
    for _ in range(reps):
        distances = tfar.copy()
        start = time.perf_counter()
        scene.run(origins, directions, distances, query="OCCLUDED")
        times.append(time.perf_counter() - start)
    return min(times), sorted(times)[len(times) // 2]


def worker(folder, triangles_key, robust, part, parts, reps, barrier, results):
    """One process of `--processes`: its share of the rays, timed per repetition after all
    processes meet at the barrier."""
    arrays = load(folder)
    triangles = arrays["static_triangles"]
    if triangles_key == "all":
        triangles = np.concatenate([triangles, arrays["toggleable_triangles"]])
    rays = np.array_split(arrays["rays"], parts)[part]
    origins, directions, tfar = split(rays)
    scene = build(triangles, robust)
    occluded(scene, origins, directions, tfar)
    for rep in range(reps):
        distances = tfar.copy()
        barrier.wait()
        start = time.perf_counter()
        scene.run(origins, directions, distances, query="OCCLUDED")
        results.put((rep, part, time.perf_counter() - start))


def parallel_rate(folder, triangles_key, robust, count, parts, reps):
    """Rays per second of `parts` processes on equal shares, per repetition all rays over
    the slowest share's time; the best repetition."""
    context = multiprocessing.get_context("spawn")
    barrier = context.Barrier(parts)
    results = context.Queue()
    processes = [
        context.Process(
            target=worker,
            args=(folder, triangles_key, robust, part, parts, reps, barrier, results),
        )
        for part in range(parts)
    ]
    for process in processes:
        process.start()
    slowest = [0.0] * reps
    for _ in range(reps * parts):
        rep, _, seconds = results.get()
        slowest[rep] = max(slowest[rep], seconds)
    for process in processes:
        process.join()
        if process.exitcode != 0:
            sys.exit(f"a worker process failed (exit code {process.exitcode})")
    return count / min(slowest)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("folder", help="one scene's dump, e.g. DIR/cornell_area")
    parser.add_argument("--reps", type=int, default=7, help="timed passes (best is kept)")
    parser.add_argument("--processes", type=int, default=1, help="also time this many processes")
    parser.add_argument(
        "--all-geometry",
        action="store_true",
        help="also trace static and toggleable triangles together against any_blocked.npy",
    )
    args = parser.parse_args()

    arrays = load(args.folder)
    rays = arrays["rays"]
    count = len(rays)
    origins, directions, tfar = split(rays)
    print(
        f"{args.folder}: {count} rays, {len(arrays['static_triangles'])} static and "
        f"{len(arrays['toggleable_triangles'])} toggleable triangles; load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )

    cases = [("static", arrays["static_triangles"], arrays["static_blocked"])]
    if args.all_geometry:
        everything = np.concatenate([arrays["static_triangles"], arrays["toggleable_triangles"]])
        cases.append(("all", everything, arrays["any_blocked"]))

    empty = build(np.zeros((0, 9), np.float32), robust=False)
    seconds, _ = best_time(empty, origins, directions, tfar, args.reps)
    print(f"empty scene (embreex's loop and the call): {count / seconds / 1e6:.2f} M rays/s, "
          f"{seconds / count * 1e9:.1f} ns a ray")

    for key, triangles, relight_blocked in cases:
        for robust in (True, False):
            scene = build(triangles, robust)
            embree_blocked = occluded(scene, origins, directions, tfar)
            differ = np.flatnonzero(embree_blocked != relight_blocked.astype(bool))
            only_embree = int(np.count_nonzero(embree_blocked[differ]))
            seconds, median = best_time(scene, origins, directions, tfar, args.reps)
            print(
                f"{key} geometry, robust={robust}: {count / seconds / 1e6:.2f} M rays/s "
                f"({seconds * 1e3:.1f} ms best of {args.reps}; median "
                f"{count / median / 1e6:.2f} M rays/s), one thread; "
                f"{int(np.count_nonzero(embree_blocked))} blocked; answers differ from "
                f"relight's on {len(differ)} of {count} rays ({only_embree} blocked only "
                f"for Embree, {len(differ) - only_embree} only for relight); agreement "
                f"{1 - len(differ) / count:.7f}"
            )
            if args.processes > 1:
                rate = parallel_rate(args.folder, key, robust, count, args.processes, args.reps)
                print(f"{key} geometry, robust={robust}: {rate / 1e6:.2f} M rays/s on "
                      f"{args.processes} processes")
            if len(differ):
                shown = differ[:5]
                print("  first differing rays (index: origin, direction, tmax): " + "; ".join(
                    f"{i}: {rays[i, 0:3].tolist()}, {rays[i, 3:6].tolist()}, {rays[i, 7]:.6g}"
                    for i in shown))


if __name__ == "__main__":
    main()
