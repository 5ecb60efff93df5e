#!/usr/bin/env bash
# The Franka Kitchen checkpoint, end to end (not bundled yet: p4 20% on validation seeds after three stages, the
# target is 0.80 on the test seeds): 300 scripted-expert demos + 200 DART-perturbed ones (the recorded action stays
# the expert's, so the demos show recoveries), a ConditionalUnet1D trained in stages (each continues the last with
# a fresh optimizer and a lower learning rate), then the fp16 copy in checkpoints/kitchen.
# Usage: bash scripts/kitchen.sh   Steps already done are kept. Env: THREADS (training, default 2).
# The stages stop at their --minutes budgets, so a rerun on another machine stops at other step counts.
set -euo pipefail
cd "$(dirname "$0")/.."
THREADS=${THREADS:-2}
F=.venv/bin/falcon
ENV=kitchen
TRAIN_ARGS=()
# shellcheck source=scripts/train_stages.sh
source scripts/train_stages.sh
add_demos "" data/kitchen.zarr 300
DATA=data/kitchen_dart.zarr  # a copy of the clean demos with the perturbed ones appended (the zarr records the noise)
add_demos data/kitchen.zarr "$DATA" 200 --seed 1000 --noise 0.1
# 2026-12-24 (session 35): the demos remade after the expert's joint moves went along the line (the joints together;
# 300/300 clean, 200 of 201 DART kept, ~9 min); THREADS=2, alone. DDIM-16 plain on validation seeds 200000-200019,
# p1-p4: stage 1 (12,178 steps in 50 min, loss 0.0129) 100/90/45/10%; stage 2 (5,500 steps in 25.0 min, loss
# 0.0111) 100/90/60/25%; stage 3 (4,800 steps in 21.0 min, loss 0.0107) 100/95/70/20%, DDPM-100 100/100/75/15%.
# Session 34's demos (joints clipped one by one) gave 100/95/60/0, 100/90/80/30 and 100/100/90/40% (DDPM-100
# 100/100/75/25%); the first expert's 95/35/0/0, 100/60/15/5 and 100/70/15/5% (docs/reproduce.md).
stage results/kitchen_ckpt "" 15000 50 3e-4
stage results/kitchen_ckpt2 results/kitchen_ckpt 5500 52 2e-4
stage results/kitchen_ckpt3 results/kitchen_ckpt2 4800 42 1e-4
$F convert "${STAGES[-1]}" checkpoints/kitchen --half
join_logs checkpoints/kitchen/train_log.csv
