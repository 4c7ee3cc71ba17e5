#!/usr/bin/env bash
# The shipped networks on the same validation scenes rendered through three lenses
# (docs/geometry.md, "How far the shipped networks carry to another lens").
# Usage: scripts/other-lenses.sh OUT (from the repository root); EGOMOCAP names the binary.
set -euo pipefail
OUT=${1:?usage: scripts/other-lenses.sh OUT}
STRETCHED=docs/cameras/stretched-calib_results.txt
E=${EGOMOCAP:-egomocap}
M=../shared/data/mocap; D=$M/deepmimic; L=../shared/data/hands/leap
mkdir -p "$OUT"
for lens in builtin egosyn stretched; do
  case $lens in
    builtin) calib=();;
    egosyn) calib=(--calib ../shared/data/calibration/fisheye.calibration.json);;
    stretched) calib=(--calib "$STRETCHED");;
  esac
  "$E" synth --out "$OUT/val-$lens" --sequences 8 --frames 40 --seed 2 "${calib[@]}" --motions \
    $M/cmu/131_02.bvh $D/humanoid3d_run.txt $D/humanoid3d_spinkick.txt $D/humanoid3d_zombie_walk.txt \
    --hands $L/pinch.csv $L/gun.csv $L/flapping.csv
  "$E" eval body --data "$OUT/val-$lens" --json > "$OUT/eval-$lens.json"
  "$E" eval hands --data "$OUT/val-$lens" --part stage --json > "$OUT/hands-$lens.json"
  "$E" synth preview "$OUT/val-$lens" --out "$OUT/preview-$lens.png" --seed 3
done
# The egosyn frames through the wrong (01_12) camera.
"$E" predict body --input "$OUT/val-egosyn" --calib ../shared/data/calibration/fisheye.calibration_01_12.json --out "$OUT/wrong.npz"
"$E" eval poses --pred "$OUT/wrong.npz" --data "$OUT/val-egosyn" --json > "$OUT/eval-wrong.json"
