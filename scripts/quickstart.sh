#!/usr/bin/env bash
# README command 1: set up, build, and bake the bundled Cornell box with the embedded baker.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
OUT=${OUT:-out/cornell_box}
build/client/cloudgi bake examples/cornell_box/cornell_box.gltf -o "$OUT" --store "$OUT/.store"
echo
echo "Lightmaps (EXR, E/pi in cd/m^2): $OUT/lightmaps/"
echo "Manifest:                        $OUT/lightmaps.json"
echo "Preview:                         $OUT/preview.png"
