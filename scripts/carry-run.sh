#!/usr/bin/env bash
# Copies what a run of scripts/body-small-stages.sh needs to go on on another machine into a
# folder of the repository: every finished stage's config.json and log.jsonl, and the weights
# of the last finished stage only (each stage starts from the previous one's weights with a
# fresh optimizer, so nothing else is needed). The stages script, given the copy as its run
# folder, skips those stages and trains the next.
#
#   scripts/carry-run.sh /work/runs/pv models/plain-vit-ablation/run
set -euo pipefail
if [ $# -ne 2 ]; then
  echo "usage: $0 RUN_FOLDER DESTINATION" >&2
  exit 2
fi
R=$1
C=$2
last=0
for n in 1 2 3 4 5 6 7 8 9 10; do
  if [ -f "$R/s$n/model.safetensors" ] || [ -f "$R/s$n.safetensors" ]; then last=$n; fi
done
if [ "$last" = 0 ]; then
  echo "$R: no finished stage (no sN/model.safetensors or sN.safetensors)" >&2
  exit 2
fi
rm -rf "$C" && mkdir -p "$C"
for n in $(seq 1 "$last"); do
  mkdir -p "$C/s$n"
  cp "$R/s$n/config.json" "$R/s$n/log.jsonl" "$C/s$n/"
done
if [ -f "$R/s$last/model.safetensors" ]; then cp "$R/s$last/model.safetensors" "$C/s$last/"; fi
if [ -f "$R/s$last.safetensors" ]; then cp "$R/s$last.safetensors" "$C/"; fi
echo "carried stages 1–$last of $R into $C (weights of stage $last)"
