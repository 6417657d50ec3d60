#!/usr/bin/env bash
# Image error of vge's fast paths against its reference render, per peers' scene (frame 0):
# early-termination thresholds, steps and integrators. Prints markdown tables.
#   bash scripts/quality-sweep.sh [SIZE]        (default 256)
set -euo pipefail
cd "$(dirname "$0")/.."
VGE=${VGE:-target/release/vge}
[ -x "$VGE" ] || cargo build --release --quiet
SIZE=${1:-256}
T=$(mktemp -d)
scenes=(engine-semi engine-opaque cthead-ct-semi cthead-ct-opaque-bone)
erel() { "$VGE" compare "$1" "$2" --json | python3 -c 'import json,sys; print(round(json.load(sys.stdin)["e_rel"], 3))'; }
ms() { "$VGE" bench frame --scene "$1" --frames 12 --warmup 1 --json "${@:2}" | python3 -c 'import json,sys; print(round(json.load(sys.stdin)["median_ms"], 1))'; }
for s in "${scenes[@]}"; do
  "$VGE" render --scene ../shared/peers/scenes/${s}_$SIZE.json --reference --out "$T/$s-ref.png" --out-float "$T/$s-ref.pfm" 2>/dev/null
done
echo "### Early ray termination (step 1, rectangle): E_rel % against the reference, and ms per frame"
echo
echo "| scene | 0.9 | 0.95 | 0.98 | 0.99 | 1.0 (off) |"
echo "|---|---|---|---|---|---|"
for s in "${scenes[@]}"; do
  row="| ${s}_$SIZE"
  for e in 0.9 0.95 0.98 0.99 1.0; do
    "$VGE" render --scene ../shared/peers/scenes/${s}_$SIZE.json --ert $e --out "$T/x.png" --out-float "$T/x.pfm" 2>/dev/null
    row="$row | $(erel "$T/x.pfm" "$T/$s-ref.pfm") % / $(ms ../shared/peers/scenes/${s}_$SIZE.json --ert $e) ms"
  done
  echo "$row |"
done
echo
echo "### Step and integrator (ERT 0.98): E_rel % against the reference, and ms per frame"
echo
echo "| scene | step 1 rectangle | step 1 pre-integrated | step 0.5 rectangle | step 0.25 rectangle | step 1 unshaded (vs unshaded reference) |"
echo "|---|---|---|---|---|---|"
for s in "${scenes[@]}"; do
  f=../shared/peers/scenes/${s}_$SIZE.json
  row="| ${s}_$SIZE"
  for opt in "--step 1" "--step 1 --integrator preintegrated" "--step 0.5" "--step 0.25"; do
    "$VGE" render --scene $f $opt --out "$T/x.png" --out-float "$T/x.pfm" 2>/dev/null
    row="$row | $(erel "$T/x.pfm" "$T/$s-ref.pfm") % / $(ms $f $opt) ms"
  done
  "$VGE" render --scene $f --shading off --reference --out "$T/u.png" --out-float "$T/u-ref.pfm" 2>/dev/null
  "$VGE" render --scene $f --shading off --out "$T/x.png" --out-float "$T/x.pfm" 2>/dev/null
  row="$row | $(erel "$T/x.pfm" "$T/u-ref.pfm") %"
  echo "$row |"
done
rm -rf "$T"
