#!/usr/bin/env bash
# The bundled MetaWorld checkpoints, end to end: per task, 100 expert demos, one small UNet, the fp16 copy in
# checkpoints/metaworld/TASK, then DDIM-10 plain vs Falcon (paper defaults) on the 50 test seeds, summarized into
# the committed checkpoints/metaworld/TASK/scores.json and rendered into the model card's MetaWorld table.
# Usage: bash scripts/metaworld.sh [TASK ...]   (default: the five bundled tasks). Steps already done are kept.
# Env: MINUTES (training budget per task, default 8), THREADS (torch threads for training, default 1),
#      WORKERS (eval processes, default 2), STAGE (all | train | eval).
set -euo pipefail
cd "$(dirname "$0")/.."
TASKS=("$@")
# default: the benchmark's tasks, as envs/metaworld.py declares them
[ ${#TASKS[@]} -gt 0 ] || read -r -a TASKS <<< "$(.venv/bin/python -c 'from envs.metaworld import BENCHMARK_TASKS as t; print(*t)')"
MINUTES=${MINUTES:-8}
THREADS=${THREADS:-1}
WORKERS=${WORKERS:-2}
STAGE=${STAGE:-all}
F=.venv/bin/falcon
for t in "${TASKS[@]}"; do
  data=data/metaworld/$t.zarr
  run=results/metaworld/${t}_ckpt
  if [ "$STAGE" != eval ]; then
    [ -d "$data" ] || $F collect metaworld --task "$t" --episodes 100 --workers 1
    if [ ! -f "$run/train_summary.json" ]; then
      $F train metaworld --task "$t" --down-dims 32,64,128 --embed-dim 32 --horizon 8 --action-steps 4 \
        --lr 5e-4 --steps 4000 --minutes "$MINUTES" --threads "$THREADS"
    fi
    $F convert "$run" "checkpoints/metaworld/$t" --half
  fi
  if [ "$STAGE" != train ]; then
    out=results/metaworld/${t}_ddim10.json
    [ -f "$out" ] || $F eval metaworld --task "$t" --solver ddim --steps 10 --compare --episodes 50 \
      --workers "$WORKERS" --threads 1 --json "$out"
    .venv/bin/python -m falcon_cli.model_card summarize "metaworld/$t" "$out" --command \
      "falcon eval metaworld --task $t --solver ddim --steps 10 --compare --episodes 50 --workers $WORKERS --threads 1"
  fi
done
[ "$STAGE" = train ] || .venv/bin/python -m falcon_cli.model_card render
