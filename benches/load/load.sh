#!/usr/bin/env bash
# Load test of `relight serve` on loopback with wrk: tile GETs, and light toggles (PATCH).
#
#   benches/load/load.sh                      # defaults below; any can be set in the environment
#   DURATION=30s LIGHT=lamp_row benches/load/load.sh
#
# Builds the release binary, starts `relight serve scenes/gallery.gltf` (baking it into
# out/gallery.bake first if that bake is missing or stale), waits for /api/health, runs wrk
# with --latency, prints the server's own counters (toggles that changed the state, mean
# recomposite time), and stops the server with SIGINT.
set -euo pipefail
cd "$(dirname "$0")/../.."

ADDR=${ADDR:-127.0.0.1:8089}
DURATION=${DURATION:-15s}
THREADS=${THREADS:-2}
GET_CONNECTIONS=${GET_CONNECTIONS:-32}
TOGGLE_CONNECTIONS=${TOGGLE_CONNECTIONS:-"1 8"}
TILE=${TILE:-16/16}
LIGHTS=${LIGHTS:-"spot_display lamp_row"}
BASE="http://$ADDR"

if ! command -v wrk >/dev/null; then
  echo "wrk is missing: installing it (apt-get install -y wrk)"
  apt-get install -y wrk >/dev/null
fi

cargo build --release --quiet
"${CARGO_TARGET_DIR:-target}/release/relight" serve scenes/gallery.gltf --addr "$ADDR" 2> out/load-serve.log &
SERVER=$!
trap 'kill -INT $SERVER 2>/dev/null; wait $SERVER 2>/dev/null || true' EXIT
echo "waiting for the server (pid $SERVER; a first run bakes gallery, see out/load-serve.log)"
until curl -sf "$BASE/api/health" >/dev/null; do
  if ! kill -0 $SERVER 2>/dev/null; then
    echo "relight serve exited:"; cat out/load-serve.log; exit 1
  fi
  sleep 0.5
done
grep -E "reused|baked|ready" out/load-serve.log | sed 's/\x1b\[[0-9;]*m//g' || true

metric() { curl -s "$BASE/metrics" | awk -v name="$1" '$1 == name { print $2 }'; }

echo
echo "== tile GET: wrk -t$THREADS -c$GET_CONNECTIONS -d$DURATION --latency $BASE/api/tiles/$TILE.png"
wrk -t"$THREADS" -c"$GET_CONNECTIONS" -d"$DURATION" --latency "$BASE/api/tiles/$TILE.png"

for light in $LIGHTS; do
  for connections in $TOGGLE_CONNECTIONS; do
    threads=$(( connections < THREADS ? connections : THREADS ))
    changed_before=$(metric 'relight_changes_total{changed="true"}')
    noop_before=$(metric 'relight_changes_total{changed="false"}')
    sum_before=$(metric relight_recomposite_seconds_sum)
    dirty_before=$(metric relight_dirty_tiles_sum)
    echo
    echo "== toggle $light: wrk -t$threads -c$connections -d$DURATION --latency -s benches/load/toggle.lua $BASE/api/lights/$light"
    wrk -t"$threads" -c"$connections" -d"$DURATION" --latency -s benches/load/toggle.lua "$BASE/api/lights/$light"
    changed=$(( $(metric 'relight_changes_total{changed="true"}') - changed_before ))
    noop=$(( $(metric 'relight_changes_total{changed="false"}') - noop_before ))
    awk -v c="$changed" -v n="$noop" -v s0="$sum_before" -v s1="$(metric relight_recomposite_seconds_sum)" \
        -v d0="$dirty_before" -v d1="$(metric relight_dirty_tiles_sum)" 'BEGIN {
      printf "server: %d toggles changed the state, %d were no-ops; mean %.0f dirty tiles and %.2f ms recomposite per change\n",
             c, n, (c ? (d1 - d0) / c : 0), (c ? (s1 - s0) * 1000 / c : 0) }'
  done
done
