#!/usr/bin/env bash
# Renders the seven training sets of models/body-small (docs/datasets.md) byte for byte as the
# shipped network saw them: the Leap wrist placed as before 2026-12-21 (`--leap-wrist
# palm-doubled`), and without the hand crops, which the body network does not read (they do
# not change the frames). Sets that are already there are skipped.
#
#   scripts/body-small-data.sh [SET...]   # default: all seven; e.g. egosynth-train egosynth-train-b
#
# Environment: EGOMOCAP (the binary; default target/release/egomocap), DATA (default /work/data),
# SHARED (the shared data folder; default ../shared), RAYON_NUM_THREADS.
set -euo pipefail
B=${EGOMOCAP:-target/release/egomocap}
DATA=${DATA:-/work/data}
M=${SHARED:-../shared}/data/mocap
D=$M/deepmimic
L=${SHARED:-../shared}/data/hands/leap
SEQUENCES=280
TRAIN=(--sequences "$SEQUENCES" --frames 150 --leap-wrist palm-doubled --motions
  "$M/cmu/131_01.bvh" "$M/cmu/01_01.amc" "$D/humanoid3d_backflip.txt" "$D/humanoid3d_cartwheel.txt"
  "$D/humanoid3d_crawl.txt" "$D/humanoid3d_dance_a.txt" "$D/humanoid3d_dance_spin.txt"
  "$D/humanoid3d_getup_facedown.txt" "$D/humanoid3d_jog.txt" "$D/humanoid3d_jump.txt"
  "$D/humanoid3d_kick.txt" "$D/humanoid3d_roll.txt" "$D/humanoid3d_sideflip.txt"
  "$D/humanoid3d_spin.txt" "$D/humanoid3d_stealthy_walk.txt"
  --hands "$L/HandSplay-110fps.csv" "$L/Waiting-110fps.csv" "$L/brian.csv" "$L/confidence-demo.csv"
  "$L/confidence2.csv" "$L/pinch-57fps.csv" "$L/rollAndPitchWithEntry.csv"
  "$L/test-paddle-rightwards.csv")
options() { # the options of one set beyond the training command's
  case $1 in
    egosynth-train) echo "--seed 1" ;;
    egosynth-train-b) echo "--seed 3" ;;
    egosynth-train-c) echo "--seed 4" ;;
    egosynth-train-d) echo "--seed 6 --head-look 0.5 --limb-jitter 0.5" ;;
    egosynth-train-e) echo "--seed 8 --head-look 0.8 --limb-jitter 0.8" ;;
    egosynth-train-f) echo "--seed 9 --head-look 0.8 --limb-jitter 0.8 --finger-jitter 1" ;;
    egosynth-train-g)
      echo "--seed 10 --head-look 0.8 --limb-jitter 0.8 --finger-jitter 1 --procedural 0.5 --leg-actions 0.6"
      ;;
    *) return 1 ;;
  esac
}
SETS=("$@")
if [ ${#SETS[@]} -eq 0 ]; then
  SETS=(egosynth-train egosynth-train-{b,c,d,e,f,g})
fi
for set in "${SETS[@]}"; do
  if ! opts=$(options "$set"); then
    echo "unknown set $set: one of egosynth-train, egosynth-train-b ... -g" >&2
    exit 2
  fi
  # meta.json is written before the first sequence, so a set is complete only when every
  # sequence has its labels; `synth` resumes a partial one after its last finished sequence.
  # (a set not begun yet has no folder: find fails there, which pipefail would make fatal)
  done_count=0
  if [ -d "$DATA/$set" ]; then
    done_count=$(find "$DATA/$set" -mindepth 2 -maxdepth 2 -name labels.npz | wc -l)
  fi
  if [ "$done_count" -ge "$SEQUENCES" ]; then
    echo "== $set is there ($done_count sequences)"
    continue
  fi
  echo "== rendering $set ($opts; $done_count of $SEQUENCES sequences there) $(date -u +%FT%TZ)"
  # shellcheck disable=SC2086 # the options are words
  "$B" synth --out "$DATA/$set" "${TRAIN[@]}" $opts
done
