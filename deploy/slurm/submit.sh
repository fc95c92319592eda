#!/usr/bin/env bash
# Submits a sharded bake to Slurm: a job array of COUNT direct shards, then (with bounces)
# one layout job after all of them succeed (the cells, laid out once for every bounce shard)
# and a job array of COUNT bounce shards after it, then one merge job after those
# (--dependency=afterok each). Prints the job ids; with --wait, waits for the merge and
# fails if any job failed.
#
#   deploy/slurm/submit.sh [--wait] SCENE COUNT OUTPUT.bake [relight bake options…]
#
# Shard files go to OUTPUT.bake.shards/ (SHARD_DIR to change it), which every node must see
# at the same path (a shared volume), as must SCENE and the binary (RELIGHT, default: relight
# on PATH). Jobs run in the current directory; SBATCH_OPTIONS adds options to every sbatch
# (a partition, a time limit, --cpus-per-task).
set -euo pipefail
wait=()
if [[ "${1:-}" == "--wait" ]]; then
  wait=(--wait)
  shift
fi
if [[ $# -lt 3 ]]; then
  echo "usage: $0 [--wait] SCENE COUNT OUTPUT.bake [relight bake options…]" >&2
  exit 2
fi
scene="$1" count="$2" output="$3"
shift 3
if ! [[ "$count" =~ ^[1-9][0-9]*$ ]]; then
  echo "$0: COUNT must be a positive whole number, not '$count'" >&2
  exit 2
fi
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
shard_dir="${SHARD_DIR:-$output.shards}"
relight="${RELIGHT:-relight}"
export RELIGHT="$relight"
mkdir -p "$shard_dir"
# A bake with --bounces 0 has no layout or bounce stage.
bounces=yes
previous=""
for argument in "$@"; do
  if [[ "$previous" == "--bounces" && "$argument" == "0" ]] || [[ "$argument" == "--bounces=0" ]]; then
    bounces=no
  fi
  previous="$argument"
done
read -r -a extra <<<"${SBATCH_OPTIONS:-}"
last=$((count - 1))
direct=$(sbatch --parsable "${extra[@]}" --job-name=relight-direct --array="0-$last" \
  --output="$shard_dir/direct-%a.log" "$here/stage.sh" direct "$count" "$scene" "$shard_dir" "$@")
echo "direct shards: job $direct"
after="$direct"
if [[ "$bounces" == yes ]]; then
  # One task (array index 0) lays the cells out into $shard_dir/cells.layout.
  layout=$(sbatch --parsable "${extra[@]}" --job-name=relight-layout --array=0 \
    --dependency="afterok:$direct" --kill-on-invalid-dep=yes --output="$shard_dir/layout.log" \
    "$here/stage.sh" layout "$count" "$scene" "$shard_dir" "$@")
  echo "layout: job $layout (after $direct)"
  bounce=$(sbatch --parsable "${extra[@]}" --job-name=relight-bounce --array="0-$last" \
    --dependency="afterok:$layout" --kill-on-invalid-dep=yes --output="$shard_dir/bounce-%a.log" \
    "$here/stage.sh" bounce "$count" "$scene" "$shard_dir" "$@")
  echo "bounce shards: job $bounce (after $layout)"
  after="$bounce"
fi
merge=$(sbatch --parsable "${extra[@]}" "${wait[@]}" --job-name=relight-merge \
  --dependency="afterok:$after" --kill-on-invalid-dep=yes --output="$shard_dir/merge.log" \
  --wrap="$(printf '%q ' "$relight" merge "$shard_dir" -o "$output")")
echo "merge: job $merge (after $after) → $output"
