#!/usr/bin/env python3
"""relight against Cycles at equal error, Cycles' bakes and relight's alternated back to back
so that each pair sees the same load (issue 23, goal 7; README "Against Cycles at equal
error").

    benches/cycles/equal_error.py --eval DIR --scene SCENE [--relight BIN] [--rounds 3]
        [--python V/bin/python] [--oracle ../shared/oracle] [--atlas-size 512]

DIR is the output of a `relight eval SCENE --bounces 0 --cycles-python … --oracle …` run (its
`cycles/scene_atlas.glb`, relight's atlas written into the scene, and
`cycles/reference/reference.exr`, the converged Cycles bake). Once: every point of a sweep
(1², 2², 4² sub-texel slots × 1…32 area samples) is baked, composed and compared with the
reference by `relight compare --cycles` (errors are deterministic), as are Cycles' 16, 64 and
256 samples. Then per round and Cycles point: Cycles' bake (its own "bake N s" line, import
and set-up excluded), then the two relight bakes on the front of the sweep (fastest for its
error) whose errors bracket Cycles', timed by the `bake N s` of relight's summary (the term
bake, load excluded); relight's time at Cycles' error is interpolated log–log between them.
Prints every time and the ratio per round. Not a test: nothing here is asserted.
"""
import argparse, math, os, re, subprocess, tempfile

parser = argparse.ArgumentParser()
parser.add_argument("--eval", required=True)
parser.add_argument("--scene", required=True)
parser.add_argument("--relight", default="target/release/relight")
parser.add_argument("--python", default=os.path.expanduser("~/.cache/oracle-venv/bin/python"))
parser.add_argument("--oracle", default="../shared/oracle")
parser.add_argument("--atlas-size", default="512")
parser.add_argument("--rounds", type=int, default=3)
args = parser.parse_args()
work = tempfile.mkdtemp()
reference = os.path.join(args.eval, "cycles", "reference", "reference.exr")

def run(command):
    return subprocess.run(command, capture_output=True, text=True, check=True).stdout

def error_of(exr, units_of_cycles=False):
    # A Cycles bake is in the reference's own units; relight's are lux (`--cycles` scales).
    said = run([args.relight, "compare", exr, reference] + ([] if units_of_cycles else ["--cycles"]))
    return float(re.search(r"relative RMSE ([0-9.e-]+)", said).group(1))

def cycles(samples):
    out = os.path.join(work, f"cycles_{samples}.exr")
    said = run([args.python, os.path.join(args.oracle, "cycles_bake.py"),
                os.path.join(args.eval, "cycles", "scene_atlas.glb"), "--out", out,
                "--res", args.atlas_size, "--samples", str(samples), "--emission",
                "--direct-only", "--seed", "1"])
    return float(re.search(r"bake ([0-9.]+)s", said).group(1)), out

def relight(sub, area, compose=False):
    bake = os.path.join(work, "x.bake")
    said = run([args.relight, "bake", args.scene, "-o", bake, "--atlas-size", args.atlas_size,
                "--bounces", "0", "--subsamples", str(sub), "--area-samples", str(area),
                "--texel-footprint", "0.5"])
    seconds = float(re.search(r", bake ([0-9.]+) s", said).group(1))
    if not compose:
        return seconds, None
    exr = os.path.join(work, "x.exr")
    run([args.relight, "compose", bake, "-o", exr])
    return seconds, error_of(exr)

print("load before:", open("/proc/loadavg").read().split()[:3], flush=True)
sweep = [(s, a) + relight(s, a, compose=True) for s in (1, 2, 4) for a in (1, 2, 4, 8, 16, 32)]
# The front: settings no other beats in both time and error.
front = sorted((p for p in sweep
                if not any(q[2] < p[2] and q[3] < p[3] for q in sweep)), key=lambda p: p[3])
targets = []
for samples in (16, 64, 256):
    _, exr = cycles(samples)
    error = error_of(exr, units_of_cycles=True)
    below = [p for p in front if p[3] <= error]
    above = [p for p in front if p[3] > error]
    if not below or not above:
        print(f"Cycles {samples} spp: error {error:.4g} outside relight's front", flush=True)
        continue
    targets.append((samples, error, max(below, key=lambda p: p[3]), min(above, key=lambda p: p[3])))
for round_ in range(args.rounds):
    for samples, error, low, high in targets:
        cycles_seconds, _ = cycles(samples)
        (t_low, _), (t_high, _) = relight(*low[:2]), relight(*high[:2])
        f = (math.log(error) - math.log(low[3])) / (math.log(high[3]) - math.log(low[3]))
        at_error = math.exp(math.log(t_low) + f * (math.log(t_high) - math.log(t_low)))
        print(f"round {round_}: Cycles {samples} spp (error {error:.4g}) {cycles_seconds:.2f} s; "
              f"relight {low[0]}x{low[0]} x {low[1]} ({low[3]:.4g}) {t_low:.3f} s, "
              f"{high[0]}x{high[0]} x {high[1]} ({high[3]:.4g}) {t_high:.3f} s; "
              f"at equal error {at_error:.3f} s: {cycles_seconds / at_error:.2f}x", flush=True)
print("load after:", open("/proc/loadavg").read().split()[:3])
