#!/usr/bin/env bash
# Issue 18's policy-quality lever on Lift: the bundled checkpoint's recipe (`falcon train lift --lr 3e-4`, a cosine
# schedule over --steps; bundled: 5,000 steps, stopped by its 42-minute budget at 4,939) at other step counts
# (LADDER, ascending: 0.25x, 0.5x and 2x by default), each converted to fp16 as the bundled one was, then
# `falcon bench quality lift` on the rungs in order of training with the bundled checkpoint among them: DDPM-100 plain and Falcon with the bundled
# checkpoint's recommended parameters, on 50 validation seeds (200000+).
# Summary: benchmarks/quality_lift.json and BENCHMARKS.md's "Policy quality" section. Steps already done are kept:
# rerun to resume (a rung's episodes stay in results/quality/quality_lift.jsonl). Env: LADDER, THREADS (training
# threads, default 2), WORKERS (default 2), EPISODES (default 50). About 2.5 h on the 2-core CPU box (training 11 + 21
# + 85 min; each rung's 100 episodes ~5 min).
set -euo pipefail
cd "$(dirname "$0")/.."
LADDER=${LADDER:-1250 2500 10000}
THREADS=${THREADS:-2}
WORKERS=${WORKERS:-2}
EPISODES=${EPISODES:-50}
F=.venv/bin/falcon
BUNDLED_STEPS=5000
[ -d data/lift.zarr ] || $F collect lift --episodes 200
below=() above=()
for steps in $LADDER; do
  run=results/quality/train_lift_$steps
  if ! grep -q '"finished": true' "$run/config.json" 2>/dev/null; then
    $F train lift --steps "$steps" --minutes 600 --lr 3e-4 --threads "$THREADS" --out "$run"
  fi
  [ -f "results/quality/lift_$steps/config.json" ] || $F convert "$run" "results/quality/lift_$steps" --half
  if [ "$steps" -lt "$BUNDLED_STEPS" ]; then below+=(--ckpt "results/quality/lift_$steps"); else above+=(--ckpt "results/quality/lift_$steps"); fi
done
$F bench quality lift "${below[@]}" --ckpt checkpoints/lift "${above[@]}" --solver ddpm --episodes "$EPISODES" \
  --workers "$WORKERS" --threads 1
