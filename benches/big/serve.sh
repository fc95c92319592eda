#!/usr/bin/env bash
# A finished bake served: the service's RSS once it answers and after the changes, and the
# latency of light changes and object toggles (the PATCH answered, every dirty tile
# recomposited) and of the bundle a client fetches after each, with its size. Each change is
# made and undone REPS times (default 10), over different lights and objects, and the light
# changes once more (a light's bounced light is then summed from the vector its first change
# kept); medians and the largest are printed.
#
#   benches/big/serve.sh BAKE_DIR LIGHT_PREFIX OBJECT_PREFIX [REPS]
#   benches/big/serve.sh /tmp/interior.bake lamp_ sculpture_        # the big interior
#
# LIGHT_PREFIX and OBJECT_PREFIX choose which lights and toggleable objects are changed (the
# first REPS of each whose name starts with them). Builds the release binary first. Figures
# in the README (*The big scene*).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
bake="$1"
light_prefix="$2"
object_prefix="$3"
reps="${4:-10}"
cargo build --release --quiet --manifest-path "$root/Cargo.toml" --bin relight
relight="${CARGO_TARGET_DIR:-$root/target}/release/relight"
port=$((20000 + RANDOM % 20000))
base="http://127.0.0.1:$port"
work="$(mktemp -d)"
"$relight" serve "$bake" --addr "127.0.0.1:$port" >"$work/serve.log" 2>&1 &
server=$!
trap 'kill "$server" 2>/dev/null; wait "$server" 2>/dev/null; rm -rf "$work"' EXIT
started=$(date +%s.%N)
until curl -sf "$base/api/health" >/dev/null; do
  kill -0 "$server" 2>/dev/null || { cat "$work/serve.log" >&2; exit 1; }
  sleep 0.2
done
printf 'serving after %.1f s\n' "$(echo "$(date +%s.%N) - $started" | bc -l)"
rss() { awk -v what="$1" '$1 == what":" {printf "%.2f GiB", $2 / 1048576}' "/proc/$server/status"; }
echo "RSS when ready: $(rss VmRSS)"

names() {
  curl -sf "$base/api/$1" | python3 -c '
import json, sys
items = json.load(sys.stdin)[sys.argv[1]]
names = [i["name"] for i in items if i["name"].startswith(sys.argv[2])]
print("\n".join(names[: int(sys.argv[3])]))' "$1" "$2" "$reps"
}
version() { curl -sf "$base/api/state" | python3 -c 'import json, sys; print(json.load(sys.stdin)["version"])'; }

# time_total of a PATCH, then of the bundle since the version before it, and its bytes.
change() {
  local path="$1" body="$2" before
  before=$(version)
  curl -sf -o /dev/null -w '%{time_total} ' -X PATCH "$base/api/$path" \
    -H 'Content-Type: application/json' -d "$body"
  curl -sf -o "$work/bundle" -w '%{time_total} %{size_download}\n' "$base/api/bundle?since=$before"
}

report() {
  python3 -c '
import statistics, sys
rows = [tuple(map(float, line.split())) for line in open(sys.argv[2]) if line.strip()]
patch, bundle, size = zip(*rows)
ms = lambda xs: "median %.1f ms, largest %.1f ms" % (1e3 * statistics.median(xs), 1e3 * max(xs))
print("%s (%d): change %s; bundle %s, median %.0f KiB" % (sys.argv[1], len(rows), ms(patch), ms(bundle), statistics.median(size) / 1024))
' "$1" "$2"
}

: >"$work/lights"
for light in $(names lights "$light_prefix"); do
  change "lights/$light" '{"on": false}' >>"$work/lights"
  change "lights/$light" '{"on": true}' >>"$work/lights"
done
: >"$work/objects"
for object in $(names objects "$object_prefix"); do
  change "objects/$object" '{"visible": false}' >>"$work/objects"
  change "objects/$object" '{"visible": true}' >>"$work/objects"
done
: >"$work/lights_again"
for light in $(names lights "$light_prefix"); do
  change "lights/$light" '{"on": false}' >>"$work/lights_again"
  change "lights/$light" '{"on": true}' >>"$work/lights_again"
done
report "light off/on" "$work/lights"
report "the same again (each light's bounced vector kept)" "$work/lights_again"
report "object hide/show" "$work/objects"
echo "RSS after the changes: $(rss VmRSS); peak $(rss VmHWM)"
