#!/usr/bin/env bash
# A change's cost through HTTP with bounced light against without: serves gallery's 3-bounce
# bake and its direct-only bake side by side and runs benches/load/changes.py against both
# (PATCH round trip, the server's recomposite_ms, the bundle a client fetches to catch up).
#
#   benches/load/changes.sh                 # 15 rounds of the four changes, off and on
#   ROUNDS=30 benches/load/changes.sh
#
# Bakes out/gallery.bake (default options, 3 bounces) and out/gallery_direct.bake
# (--bounces 0) first if they are missing or stale (the same caches `cargo bench --bench
# toggle` uses).
set -euo pipefail
cd "$(dirname "$0")/../.."

ROUNDS=${ROUNDS:-15}
BOUNCED=${BOUNCED_ADDR:-127.0.0.1:8131}
DIRECT=${DIRECT_ADDR:-127.0.0.1:8132}
RELIGHT="${CARGO_TARGET_DIR:-target}/release/relight"

cargo build --release --quiet
mkdir -p out
"$RELIGHT" serve scenes/gallery.gltf --bake-dir out/gallery.bake --addr "$BOUNCED" \
  --reset-state 2> out/changes-bounced.log &
FIRST=$!
"$RELIGHT" serve scenes/gallery.gltf --bake-dir out/gallery_direct.bake --bounces 0 \
  --addr "$DIRECT" --reset-state 2> out/changes-direct.log &
SECOND=$!
trap 'kill -INT $FIRST $SECOND 2>/dev/null; wait $FIRST $SECOND 2>/dev/null || true' EXIT
for addr in "$BOUNCED" "$DIRECT"; do
  until curl -sf "http://$addr/api/health" >/dev/null; do
    for pid in $FIRST $SECOND; do
      if ! kill -0 "$pid" 2>/dev/null; then
        echo "relight serve exited:"; cat out/changes-bounced.log out/changes-direct.log; exit 1
      fi
    done
    sleep 0.5
  done
done
python3 benches/load/changes.py "http://$BOUNCED" "http://$DIRECT" --rounds "$ROUNDS"
