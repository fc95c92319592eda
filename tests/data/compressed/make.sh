#!/usr/bin/env bash
# Remakes the compressed test scenes from scenes/cornell.gltf with the real encoders, and
# each one's reference decode (glTF Transform decodes Draco with Google's draco3dgltf and
# meshopt with meshoptimizer's own decoder, and writes the geometry uncompressed). The
# tests (tests/it/compressed.rs) load each compressed file with relight's decoders and
# compare every mesh with the reference decode's, bit for bit.
#
#   bash tests/data/compressed/make.sh      # needs node and npm (the registry)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
scenes=$(cd "$here/../../../scenes" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
npm init -y >/dev/null
npm install --no-audit --no-fund @gltf-transform/cli@4.5.1 gltfpack@1.3.0 >/dev/null
cp "$scenes/cornell.gltf" "$scenes/cornell.bin" .
transform=node_modules/.bin/gltf-transform
# Draco (edgebreaker, quantized attributes) and meshopt (octahedral normals, quantized) by
# glTF Transform; meshopt with the exponential filter (float positions) by gltfpack, as
# EXT_meshopt_compression and as KHR_meshopt_compression (the same geometry).
"$transform" draco cornell.gltf cornell.draco.glb
"$transform" meshopt cornell.gltf cornell.meshopt.glb
npx gltfpack -i cornell.gltf -o cornell.gltfpack-ext.glb -cc -ce ext -vpf -kn -km -ke
npx gltfpack -i cornell.gltf -o cornell.gltfpack-khr.glb -cc -ce khr -vpf -kn -km -ke
for name in draco meshopt gltfpack-ext; do
    "$transform" copy "cornell.$name.glb" "cornell.$name.decoded.glb"
done
cp cornell.*.glb "$here/"
