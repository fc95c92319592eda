#!/bin/bash
# relight's shadow-ray queries and Embree's on the same rays, alternated ROUNDS times (issue 23):
# relight's `cargo bench --bench rays` on one scene (static_only, texel_batches; criterion's
# estimate, then its fastest and median sample), embree_occluded.c (Embree's C API; static
# geometry, then static and toggleable; 1 and 2 threads) and embree.py (embreex; 1 thread and
# 2 processes), each line with the load average. Not part of cargo test or .ci/run.
#
#   RELIGHT_DUMP_RAYS=/tmp/dump cargo bench --bench rays -- --test shadow_rays   # once
#   PYTHON=VENV/bin/python benches/rays/compare.sh /tmp/dump/cornell_area [ROUNDS]
#
# PYTHON: a python with numpy and embreex (embree.py's doc); the C file is built with cc
# against Debian's libembree-dev into ${CARGO_TARGET_DIR:-target}/embree_occluded.
set -euo pipefail
cd "$(dirname "$0")/../.."
dump=${1:?usage: compare.sh DUMP/SCENE [ROUNDS]}
rounds=${2:-2}
scene=$(basename "$dump")
python=${PYTHON:-python3}
target=${CARGO_TARGET_DIR:-target}
mkdir -p "$target"
cc -O2 -o "$target/embree_occluded" benches/rays/embree_occluded.c -lembree3 -lpthread -lm
rays=$("$python" -c "import numpy, sys; print(len(numpy.load(sys.argv[1])))" "$dump/rays.npy")
for round in $(seq 1 "$rounds"); do
    echo "=== round $round: relight, $(uptime)"
    cargo bench --bench rays -- "shadow_rays/$scene/(static_only|texel_batches)" 2>&1 |
        grep -E "^shadow_rays|thrpt:  \[[0-9]"
    for bench in static_only texel_batches; do
        "$python" - "$target/criterion/shadow_rays/$scene/$bench/new/sample.json" "$rays" "$bench" <<'PY'
import json, sys
sample = json.load(open(sys.argv[1]))
per_pass = sorted(t / i for t, i in zip(sample["times"], sample["iters"]))  # ns
rays = int(sys.argv[2])
print(f"relight {sys.argv[3]}: fastest sample {rays / per_pass[0] * 1e3:.2f} M rays/s, "
      f"median sample {rays / per_pass[len(per_pass) // 2] * 1e3:.2f}")
PY
    done
    echo "=== round $round: embree_occluded.c, $(uptime)"
    "$target/embree_occluded" "$dump" 15 2 | grep -E "thread|agreement"
    "$target/embree_occluded" "$dump" 15 2 all | grep -E "thread|agreement"
    echo "=== round $round: embree.py, $(uptime)"
    "$python" benches/rays/embree.py "$dump" --reps 15 --processes 2 --all-geometry |
        grep -v "first differing"
done
echo "=== done, $(uptime)"
