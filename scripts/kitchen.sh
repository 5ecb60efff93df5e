#!/usr/bin/env bash
# The Franka Kitchen checkpoint, end to end: 300 scripted-expert demos + 300 DART-perturbed ones (the recorded action
# stays the expert's, so the demos show recoveries), a ConditionalUnet1D trained in stages (each continues the last
# with a fresh optimizer and a lower learning rate), then the fp16 copy in checkpoints/kitchen/in_training until the
# checkpoint reaches its target (DDPM-100 plain p4 >= 0.80 on the test seeds), then in checkpoints/kitchen.
# Usage: bash scripts/kitchen.sh   Steps already done are kept. Env: THREADS (training, default 2).
# The stages stop at their --minutes budgets, so a rerun on another machine stops at other step counts. A session
# that continues the training without the earlier stages' results/ runs the next stage by hand, with
# --init checkpoints/kitchen/in_training, and appends it here.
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
add_demos data/kitchen.zarr "$DATA" 300 --seed 1000 --noise 0.2
# 2026-12-25: the in_training checkpoint (THREADS=2, alone; its chain ran under data/k2*.zarr and results/k2_ckpt*,
# the names its config.json records): the clean collect 300/300 (71,155 steps), the perturbed one 300 kept of the 415
# seeds 1000-1414 (76,906 steps); stage 1 10,589 steps in 50 min (loss 0.0244), stage 2 5,500 in 24.3 min (0.0214),
# stage 3 4,800 in 21.9 min (0.0200; run with --minutes 24, not reached). DDIM-16 plain p1-p4 on validation seeds
# 200000-200049: 98/86/42/8, 100/92/40/6, 100/98/66/26%; stage 3 on 200000-200099 100/97/63/28% (the model card has
# DDPM-100 and Falcon). Before (2026-12-24): 200 perturbed demos at --noise 0.1 (199 of 200 kept); stage 3 DDIM-16
# 100/95/70/20% on 200000-200019 (stage 3 here: 100/100/60/30%). Session 34's demos (joints clipped one by one) gave
# stage 3 100/100/90/40% on 200000-200019.
# Tried and not kept (2026-12-25): a stage 4 (--init stage 3, --steps 4800 --minutes 24 --lr 5e-5; 4,800 steps in
# 21.2 min, loss 0.0196): DDIM-16 100/98/64/24% on 200000-200099. The same stage 4 on 300 more perturbed demos at
# --noise 0.2 (add_demos "$DATA" data/kitchen_dart2.zarr 300 --seed 1415 --noise 0.2: 300 kept of the 418 seeds
# 1415-1832, 77,277 steps; 900 demos; 4,800 steps in 21.6 min, loss 0.0241): 100/97/57/12%.
# The expert changed after these weights (2026-12-25, the microwave pull: the hand keeps its orientation, aimed at
# -1.0 rad; the clean demos before left the door 0.17-0.20 rad from its goal): the weights' demos came from the expert
# as it was at commit e61c7cc (`git show e61c7cc:envs/kitchen_expert.py`), so a rerun of this script now makes other
# demos (clean 300/300, 70,654 steps; perturbed 300 kept of the 330 seeds 1000-1329, 76,467 steps). Tried and not
# kept: a stage 4 on those (--init stage 3 as above, --steps 8000 --minutes 40 --lr 1e-4 on the new 600 demos; all
# 8,000 steps in 38.6 min, loss 0.0193): DDIM-16 100/98/65/27% on 200000-200099 (p4 paired with stage 3: 10 both,
# 18 only stage 3, 17 only stage 4); the policy's microwave misses are not the door stopping short but the hand
# closing away from the handle (scripts/kitchen_trace.py; the model card's "where it fails").
stage results/kitchen_ckpt "" 15000 50 3e-4
stage results/kitchen_ckpt2 results/kitchen_ckpt 5500 52 2e-4
stage results/kitchen_ckpt3 results/kitchen_ckpt2 4800 42 1e-4
$F convert "${STAGES[-1]}" checkpoints/kitchen/in_training --half
join_logs checkpoints/kitchen/in_training/train_log.csv
