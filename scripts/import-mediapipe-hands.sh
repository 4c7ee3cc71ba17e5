#!/usr/bin/env bash
# Redoes models/hands-mediapipe/: downloads the mediapipe 0.10.14 wheel (Apache-2.0, Google)
# with pip, checks the hand landmark model's sha256, and converts it with
# `egomocap import mediapipe-hands` (docs/mediapipe-hands.md).
#
# Usage: scripts/import-mediapipe-hands.sh [OUT_DIR]   (default: models/hands-mediapipe)
# Environment: EGOMOCAP (the egomocap binary; default: `cargo run --release -p egomocap --`),
#              WHEEL_DIR (where the wheel is kept; default: a temporary folder), PYTHON (python3).
set -euo pipefail

out=${1:-models/hands-mediapipe}
python=${PYTHON:-python3}
want_sha=11c272b891e1a99ab034208e23937a8008388cf11ed2a9d776ed3d01d0ba00e3
member=mediapipe/modules/hand_landmark/hand_landmark_full.tflite

dir=${WHEEL_DIR:-$(mktemp -d)}
wheel=$(ls "$dir"/mediapipe-0.10.14-*.whl 2>/dev/null | head -1 || true)
if [[ -z $wheel ]]; then
    # The wheel is platform-specific, but the model inside is the same in every one.
    "$python" -m pip download mediapipe==0.10.14 --no-deps --dest "$dir" \
        --python-version 3.11 --platform manylinux_2_17_x86_64 --only-binary=:all:
    wheel=$(ls "$dir"/mediapipe-0.10.14-*.whl | head -1)
fi
got_sha=$("$python" - "$wheel" "$member" <<'PY'
import hashlib, sys, zipfile
print(hashlib.sha256(zipfile.ZipFile(sys.argv[1]).read(sys.argv[2])).hexdigest())
PY
)
if [[ $got_sha != "$want_sha" ]]; then
    echo "error: $wheel: $member has sha256 $got_sha, expected $want_sha" >&2
    exit 1
fi
if [[ -n ${EGOMOCAP:-} ]]; then
    "$EGOMOCAP" import mediapipe-hands --wheel "$wheel" --out "$out"
else
    cargo run --release -p egomocap -- import mediapipe-hands --wheel "$wheel" --out "$out"
fi
