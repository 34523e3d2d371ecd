#!/usr/bin/env bash
# The main job behind `make demo`: a real local training run of the sit task (learner + 2 Ray actors, the
# built-in motion dataset), bounded in time, with the status endpoint up; then a video of the resulting
# policy and the training curves. A periodic evaluation every 30 s (the first as soon as a checkpoint exists)
# puts a policy preview on the dashboard; the clips stay in RUN/previews/ after the run. Override with
# PHYSHSI_DEMO_DURATION (e.g. 10m), PHYSHSI_DEMO_EVAL_EVERY (e.g. 1m) and PHYSHSI_DEMO_RUN.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=.venv/bin
RUN=${PHYSHSI_DEMO_RUN:-runs/demo}
DURATION=${PHYSHSI_DEMO_DURATION:-3m}
EVAL_EVERY=${PHYSHSI_DEMO_EVAL_EVERY:-30s}

"$BIN/physhsi" doctor
echo
echo "== training the sit task for $DURATION (dashboard with a policy preview every $EVAL_EVERY:" \
  "http://127.0.0.1:8080/ while it runs; Ctrl-C stops cleanly)"
"$BIN/physhsi" train --config configs/demo.yaml --run-dir "$RUN" --duration "$DURATION" --progress-every 10 \
  --eval-every "$EVAL_EVERY" --eval-trials 8
CKPT=$(ls -1 "$RUN"/checkpoints/*.pt 2>/dev/null | tail -n 1 || true)
if [ -z "$CKPT" ]; then
  echo "demo: no checkpoint was written (no update finished in $DURATION); try PHYSHSI_DEMO_DURATION=10m" >&2
  exit 1
fi
echo
echo "== rendering 2 episodes of the trained policy"
"$BIN/physhsi" render --checkpoint "$CKPT" --task sit --episodes 2 --seconds 6 --width 320 --height 240 \
  --tile --out "$RUN/sit.mp4"
"$BIN/physhsi" plot "$RUN" --out "$RUN/curves.png"
echo
echo "demo finished:"
echo "  run directory : $RUN (config.yaml, metrics.csv, checkpoints/)"
echo "  checkpoint    : $CKPT"
echo "  video         : $RUN/sit.mp4"
echo "  curves        : $RUN/curves.png"
echo "  evaluate it   : $BIN/physhsi eval --checkpoint $CKPT --task sit --trials 64"
echo "  compare with  : $BIN/physhsi eval --checkpoint policies/sit.pt --trials 64   (the shipped sit policy, docs/results.md)"
# the dashboard went with the run; its last 10 previews did not (NNNNNN.webp, oldest first; NNNNNN.json holds
# the weight version and the success / fall count of the shown episodes)
PREVIEWS=$(ls -1 "$RUN"/previews/*.webp 2>/dev/null | wc -l || true)
echo "  previews      : $PREVIEWS policy previews in $RUN/previews/ (animated WebP, oldest first; open one in a browser)"
