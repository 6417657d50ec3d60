#!/usr/bin/env bash
# Regenerates docs/sim/: the runs and sweeps docs/vge-sim.md quotes. About a minute on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -q
V=target/release/vge
OUT=docs/sim
D=../shared/datasets
CTHEAD=("$D/cthead" --raw-dims 256,256,113 --raw-type u16 --raw-endian big --raw-spacing 1,1,2)
PAR=(--size 256 --projection parallel)
PER=(--size 256 --projection perspective --fov 40)
mkdir -p "$OUT"
run() { local name=$1; shift; echo "== $name: vge sim $*"; "$V" sim "$@" --out "$OUT/$name" | tee "$OUT/$name/stdout.txt"; }
mkdir -p "$OUT"/{engine-semi,queue-paged,queue-flat,banks,watermark,tf-engine-parallel,tf-engine-perspective,tf-cthead-parallel,tf-cthead-perspective}
run engine-semi "${PAR[@]}" --preset semi
run watermark "${PAR[@]}" --preset semi --refill watermark
run queue-paged "${PAR[@]}" --preset semi --sweep queue=1..256
run queue-flat "${PAR[@]}" --preset semi --mem-miss 4 --sweep queue=1..256
run banks "${PAR[@]}" --preset semi --sweep banks=1..16
run tf-engine-parallel "${PAR[@]}" --sweep tf
run tf-engine-perspective "${PER[@]}" --sweep tf
run tf-cthead-parallel "${CTHEAD[@]}" "${PAR[@]}" --sweep tf
run tf-cthead-perspective "${CTHEAD[@]}" "${PER[@]}" --sweep tf
