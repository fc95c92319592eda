#!/usr/bin/env bash
# Mixed load on `relight serve`: readers and writers at once, for the README's reliability
# figures. Two wrk processes run side by side for DURATION: READERS connections GET a tile,
# WRITERS connections toggle a light (benches/load/toggle.lua). Prints both wrk summaries
# (requests, latency percentiles, non-2xx answers, socket errors), the server's own counters,
# and whether the server still answers /api/health afterwards.
#
#   benches/load/mixed.sh                          # 60 s, 32 readers, 4 writers, gallery
#   DURATION=20s WRITERS=8 benches/load/mixed.sh
set -euo pipefail
cd "$(dirname "$0")/../.."

ADDR=${ADDR:-127.0.0.1:8091}
DURATION=${DURATION:-60s}
READERS=${READERS:-32}
WRITERS=${WRITERS:-4}
TILE=${TILE:-16/16}
LIGHT=${LIGHT:-spot_display}
SCENE=${SCENE:-scenes/gallery.gltf}
BASE="http://$ADDR"

if ! command -v wrk >/dev/null; then
  echo "wrk is missing: installing it (apt-get install -y wrk)"
  apt-get install -y wrk >/dev/null
fi

cargo build --release --quiet
mkdir -p out
"${CARGO_TARGET_DIR:-target}/release/relight" serve "$SCENE" --addr "$ADDR" --reset-state 2> out/mixed-serve.log &
SERVER=$!
trap 'kill -INT $SERVER 2>/dev/null; wait $SERVER 2>/dev/null || true' EXIT
until curl -sf "$BASE/api/health" >/dev/null; do
  if ! kill -0 $SERVER 2>/dev/null; then
    echo "relight serve exited:"; cat out/mixed-serve.log; exit 1
  fi
  sleep 0.5
done

metric() { curl -s "$BASE/metrics" | awk -v name="$1" '$1 == name { print $2 }'; }
changed_before=$(metric 'relight_changes_total{changed="true"}')

echo "== $DURATION: $READERS readers (GET /api/tiles/$TILE.png) and $WRITERS writers (PATCH /api/lights/$LIGHT) at once"
wrk -t1 -c"$READERS" -d"$DURATION" --latency "$BASE/api/tiles/$TILE.png" > out/mixed-readers.txt &
READER=$!
wrk -t1 -c"$WRITERS" -d"$DURATION" --latency -s benches/load/toggle.lua "$BASE/api/lights/$LIGHT" > out/mixed-writers.txt
wait $READER
echo "-- readers"; cat out/mixed-readers.txt
echo "-- writers"; cat out/mixed-writers.txt
changed=$(( $(metric 'relight_changes_total{changed="true"}') - changed_before ))
echo "server: $changed changes committed (each saved to the state file before it was answered)"
curl -sf "$BASE/api/health" && echo " <- /api/health after the load"
