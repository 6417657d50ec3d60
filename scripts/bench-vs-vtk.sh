#!/usr/bin/env bash
# Side-by-side timing of vge and VTK's CPU ray caster (vtkFixedPointVolumeRayCastMapper) on the
# peers' scenes, in one run: VTK, then vge, then VTK again, per scene. Prints a markdown table.
#   bash ../shared/peers/setup.sh        # once
#   bash scripts/bench-vs-vtk.sh [SCENE...] > table.md
set -euo pipefail
cd "$(dirname "$0")/.."
PEERS=../shared/peers
VGE=${VGE:-target/release/vge}
[ -x "$VGE" ] || cargo build --release --quiet
scenes=("$@")
[ ${#scenes[@]} -gt 0 ] || scenes=(engine-semi_256 engine-semi_512 engine-opaque_256 engine-opaque_512 \
  cthead-ct-semi_256 cthead-ct-semi_512 cthead-ct-opaque-bone_256 cthead-ct-opaque-bone_512)
out=$(mktemp -d)
vtk() { bash "$PEERS/run_scene.sh" "$1" "$out" 2>&1 | sed -n 's/^median \([0-9.]*\) ms.*/\1/p'; }
echo "| scene | VTK before (ms) | vge (ms) | VTK after (ms) | speed-up (VTK mean / vge) | vge samples/frame |"
echo "|---|---|---|---|---|---|"
for s in "${scenes[@]}"; do
  a=$(vtk "$s")
  j=$("$VGE" bench frame --scene "$PEERS/scenes/$s.json" --frames 36 --warmup 2 --json)
  v=$(echo "$j" | python3 -c 'import json,sys; print(round(json.load(sys.stdin)["median_ms"], 1))')
  n=$(echo "$j" | python3 -c 'import json,sys; print(int(json.load(sys.stdin)["samples_per_frame"]))')
  b=$(vtk "$s")
  r=$(python3 -c "print(round(($a + $b) / 2 / $v, 2))")
  echo "| $s | $a | $v | $b | ${r}x | $n |"
done
