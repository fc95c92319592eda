#!/usr/bin/env bash
# The sharded bake against the one-machine bake, on one machine, one process at a time:
# wall and CPU seconds and peak RSS of the whole bake, of every shard of both stages, of the layout stage
# between them (run once; its CPU counts with the shards') and of the merge;
# the largest shard over the mean per stage, the shards' CPU over the bake's, the merge over
# the bake, and whether the merged bake is byte-identical.
#
#   benches/shards/run.sh [SCENE [N [relight bake options…]]]   # default scenes/gallery.gltf 4
#
# With NO_LAYOUT_STAGE=1 the layout stage is left out and every bounce shard lays the cells
# out itself (the sharded bake before stage layout), for a comparison in the same hour.
#
# With KEEP_BAKE=DIR the one-machine bake is kept there (for benches/big/serve.sh).
#
# Builds the release binary first (into $CARGO_TARGET_DIR if set, else target/). Figures in
# the README (*Sharded bakes*).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
scene="${1:-$root/scenes/gallery.gltf}"
count="${2:-4}"
shift $(($# < 2 ? $# : 2))
cargo build --release --quiet --manifest-path "$root/Cargo.toml" --bin relight
relight="${CARGO_TARGET_DIR:-$root/target}/release/relight"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# "wall cpu peak-RSS-in-GB" of one command (its output kept in $work/last.log).
measure() {
  local started ended
  started=$(date +%s.%N)
  /usr/bin/time -f "%U %S %M" -o "$work/time" "$@" >"$work/last.log" 2>&1
  ended=$(date +%s.%N)
  read -r user system rss_kb <"$work/time"
  echo "$(echo "$ended - $started" | bc -l) $(echo "$user + $system" | bc -l) $(echo "$rss_kb / 1048576" | bc -l)"
}
# The largest peak RSS of any shard, layout or merge process.
shard_rss=0
note_rss() {
  shard_rss=$(echo "if ($1 > $shard_rss) $1 else $shard_rss" | bc -l)
}

read -r bake_wall bake_cpu bake_rss < <(measure "$relight" bake "$scene" -o "$work/whole.bake" "$@")
printf 'one machine: %.2f s wall, %.2f s CPU, peak RSS %.2f GiB; bake %s\n' "$bake_wall" \
  "$bake_cpu" "$bake_rss" "$(du -sh "$work/whole.bake" | cut -f1)"
# A bake with --bounces 0 has no layout or bounce stage.
stages=(direct layout bounce)
previous=""
for argument in "$@"; do
  if [[ "$previous" == "--bounces" && "$argument" == "0" ]] || [[ "$argument" == "--bounces=0" ]]; then
    stages=(direct)
  fi
  previous="$argument"
done
if [[ "${NO_LAYOUT_STAGE:-}" == 1 && "${#stages[@]}" -gt 1 ]]; then
  stages=(direct bounce)
fi
shard_cpu=0
for stage in "${stages[@]}"; do
  if [[ "$stage" == layout ]]; then
    # Once, after every direct shard: the cells for every bounce shard.
    read -r wall cpu rss < <(measure "$relight" bake "$scene" --shard "0/$count" --stage layout \
      -o "$work/shards" "$@")
    shard_cpu=$(echo "$shard_cpu + $cpu" | bc -l)
    note_rss "$rss"
    printf 'layout stage (once): %.2f s wall, %.2f s CPU, peak RSS %.2f GiB\n' "$wall" "$cpu" "$rss"
    continue
  fi
  walls=()
  for ((i = 0; i < count; i++)); do
    read -r wall cpu rss < <(measure "$relight" bake "$scene" --shard "$i/$count" --stage "$stage" \
      -o "$work/shards" "$@")
    walls+=("$wall")
    shard_cpu=$(echo "$shard_cpu + $cpu" | bc -l)
    note_rss "$rss"
    printf '  %s %d/%d: %.2f s wall, %.2f s CPU, peak RSS %.2f GiB\n' "$stage" "$i" "$count" \
      "$wall" "$cpu" "$rss"
  done
  max=$(printf '%s\n' "${walls[@]}" | sort -g | tail -1)
  mean=$(printf '%s\n' "${walls[@]}" | awk '{s += $1} END {print s / NR}')
  printf '%s stage: largest shard / mean = %.3f\n' "$stage" "$(echo "$max / $mean" | bc -l)"
done
read -r merge_wall merge_cpu merge_rss < <(measure "$relight" merge "$work/shards" -o "$work/merged.bake")
note_rss "$merge_rss"
printf 'merge: %.2f s wall, %.2f s CPU, peak RSS %.2f GiB (%.1f %% of the bake'"'"'s wall time)\n' \
  "$merge_wall" "$merge_cpu" "$merge_rss" "$(echo "100 * $merge_wall / $bake_wall" | bc -l)"
printf 'largest peak RSS of a shard, the layout stage or the merge: %.2f GiB\n' "$shard_rss"
printf 'shards'"'"' CPU / the bake'"'"'s: %.3f (with the merge: %.3f)\n' \
  "$(echo "$shard_cpu / $bake_cpu" | bc -l)" "$(echo "($shard_cpu + $merge_cpu) / $bake_cpu" | bc -l)"
if diff -r "$work/whole.bake" "$work/merged.bake" >/dev/null; then
  echo "merged bake: byte-identical to the one-machine bake"
else
  echo "merged bake: DIFFERS from the one-machine bake" >&2
  exit 1
fi
if [[ -n "${KEEP_BAKE:-}" ]]; then
  rm -rf "$KEEP_BAKE"
  mv "$work/whole.bake" "$KEEP_BAKE"
  echo "one-machine bake kept at $KEEP_BAKE"
fi
