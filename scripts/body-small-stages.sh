#!/usr/bin/env bash
# The ten training stages of models/body-small (its MODEL_CARD.md: data, seeds, learning rates,
# and the cuts of stages 1 and 2) for any body preset, e.g. the plain-vit ablation at the
# shipped network's budget:
#
#   scripts/body-small-stages.sh plain-vit /work/runs/plain-vit
#
# Idempotent: run it again after an interruption (a session's end, Ctrl-C) and each stage
# resumes from its last checkpoint; finished stages are skipped. Environment: EGOMOCAP (the
# binary; default target/release/egomocap), DATA (the folder of the README's training sets;
# default /work/data), VAL (validation set; default $DATA/egosynth-val), RAYON_NUM_THREADS.
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 PRESET RUN_FOLDER" >&2
  exit 2
fi
PRESET=$1
R=$2
B=${EGOMOCAP:-target/release/egomocap}
D=${DATA:-/work/data}
VAL=${VAL:-$D/egosynth-val}
complete() { # whether every sequence the folder's meta.json plans has its labels written
  local planned finished
  [ -f "$1/meta.json" ] || return 1
  planned=$(sed -n 's/^ *"sequences": *\([0-9]*\).*/\1/p' "$1/meta.json")
  finished=$(find "$1" -mindepth 2 -maxdepth 2 -name labels.npz | wc -l)
  [ -n "$planned" ] && [ "$finished" -ge "$planned" ]
}
need() { # the training sets a stage reads (its --data values), checked when the stage comes,
  # so that the early stages can run while the later sets are still being rendered
  local reading=0 arg
  for arg in "$@"; do
    case $arg in
      --data) reading=1 ;;
      --*) reading=0 ;;
      *) if [ $reading = 1 ] && ! complete "$arg"; then
        echo "$arg is missing or unfinished: render it with scripts/body-small-data.sh $(basename "$arg")" >&2
        exit 2
      fi ;;
    esac
  done
}
if ! complete "$VAL"; then
  echo "$VAL is missing or unfinished: render it with the README's validation command (Datasets)" >&2
  exit 2
fi
mkdir -p "$R"
# The last stage whose weights are there: it and the stages before it are skipped, whether
# or not their own weights are there (a run carried to a new machine has only its latest
# stage's weights, `$R/sN/model.safetensors`, and the earlier stages' logs).
LAST=0
for n in 1 2 3 4 5 6 7 8 9 10; do
  if [ -f "$R/s$n/model.safetensors" ] || [ -f "$R/s$n.safetensors" ]; then LAST=$n; fi
done
C=(--val "$VAL" --preset "$PRESET" --batch 16 --uv-loss 1 --heatmap-loss 0.2 --val-frames 512
   --checkpoint-every 100)
T=$D/egosynth-train
stage() { # stage folder, then its own `train body` arguments
  local s=$1
  shift
  if [ "${s#s}" -le "$LAST" ]; then return; fi
  need "$@"
  echo "== stage $s $(date -u +%FT%TZ)"
  "$B" train body "${C[@]}" --out "$R/$s" "$@"
}
# Stages 1 and 2 were cut short of their schedules; their checkpoints went on as weights.
if [ "$LAST" -lt 1 ]; then
  stage s1 --data "$T" --steps 5000 --lr 5e-4 --warmup 200 --seed 1 --validate-every 500 \
    --stop-after 1250
  "$B" train export "$R/s1" --out "$R/s1.safetensors"
fi
if [ "$LAST" -lt 2 ]; then
  stage s2 --data "$T" --init "$R/s1.safetensors" --steps 1600 --lr 4.4e-4 --warmup 20 --seed 2 \
    --validate-every 400 --stop-after 600
  "$B" train export "$R/s2" --out "$R/s2.safetensors"
fi
stage s3 --data "$T" --init "$R/s2.safetensors" --steps 300 --lr 3.109e-4 --warmup 20 --seed 3 \
  --validate-every 300
stage s4 --data "$T" --init "$R/s3/model.safetensors" --steps 3200 --lr 3e-4 --warmup 50 --seed 4 \
  --validate-every 800
stage s5 --data "$T" "$D/egosynth-train-b" --init "$R/s4/model.safetensors" --steps 3000 \
  --lr 2.5e-4 --warmup 50 --seed 5 --validate-every 1000
stage s6 --data "$T" "$D"/egosynth-train-{b,c} --init "$R/s5/model.safetensors" --steps 2800 \
  --lr 2e-4 --warmup 50 --seed 6 --validate-every 700
stage s7 --data "$T" "$D"/egosynth-train-{b,c,d} --init "$R/s6/model.safetensors" --steps 2500 \
  --lr 2e-4 --warmup 50 --seed 7 --validate-every 625
stage s8 --data "$T" "$D"/egosynth-train-{b,c,d,e} --init "$R/s7/model.safetensors" --steps 2200 \
  --lr 1.5e-4 --warmup 50 --seed 8 --validate-every 550
stage s9 --data "$T" "$D"/egosynth-train-{b,c,d,e,f} --init "$R/s8/model.safetensors" \
  --steps 2400 --lr 1e-4 --warmup 50 --seed 9 --validate-every 600
stage s10 --data "$T" "$D"/egosynth-train-{b,c,d,e,f,g} --init "$R/s9/model.safetensors" \
  --steps 2400 --lr 1e-4 --warmup 50 --seed 10 --validate-every 600
"$B" train curve "$R"/s{1,2,3,4,5,6,7,8,9,10} --out "$R/loss.png"
echo "== done $(date -u +%FT%TZ): $R/s10/model.safetensors"
