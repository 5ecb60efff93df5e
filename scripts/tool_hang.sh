#!/usr/bin/env bash
# The ToolHang checkpoint, end to end: 200 scripted-expert demos (seeds from 0, failed seeds skipped; 200 more with
# the tool phase perturbed, then 200 with the tool grasped off-centre, for the last two stages), the Can-size
# ConditionalUnet1D (64/128/256) on 53-dim observations and 7-dim actions trained in stages (each continues the last
# with a fresh optimizer and its own cosine schedule), each stage's fp16 copy in checkpoints/tool_hang/in_training
# until the checkpoint reaches its target (DDPM-100 plain >= 0.50 on the test seeds), then in checkpoints/tool_hang.
# Usage: bash scripts/tool_hang.sh   Steps already done are kept. Env: THREADS (training, default 2).
# The stages stop at their --minutes budgets, so a rerun on another machine stops at other step counts. A session
# that continues the training without the earlier stages' results/ runs the next stage by hand, with
# --init checkpoints/tool_hang/in_training, and appends it here.
set -euo pipefail
cd "$(dirname "$0")/.."
THREADS=${THREADS:-2}
F=.venv/bin/falcon
ENV=tool_hang
TRAIN_ARGS=()
# shellcheck source=scripts/train_stages.sh
source scripts/train_stages.sh
DATA=data/tool_hang.zarr
add_demos "" "$DATA" 200 --workers 2
# 2026-12-23 (session 24): THREADS=2, alone
stage results/tool_hang_ckpt "" 8000 35 3e-4
# 2026-12-23 (session 25): THREADS=2, alone
stage results/tool_hang_ckpt2 results/tool_hang_ckpt 12000 100 3e-4
# 2026-12-23 (session 26): THREADS=2, alone; steps sized so that the cosine ends within the budget
stage results/tool_hang_ckpt3 results/tool_hang_ckpt2 8000 85 1e-4
# 2026-12-23 (session 27), tried and not kept: `stage results/tool_hang_ckpt4 results/tool_hang_ckpt3 7500 80 2e-4`
# (7,287 steps, loss 0.0020) scored 8/30 DDPM-100 plain on validation seeds 200000-200029, stage 3 15/30 on the
# same seeds, so stage 4 is not in the chain.
# 2026-12-24 (session 28), tried and not kept: 400 demos (`cp -r data/tool_hang.zarr data/tool_hang_400.zarr`, then
# `$F collect tool_hang --episodes 200 --out data/tool_hang_400.zarr --workers 2`, which appends 200 demos from the
# seed after the last one there), then `stage results/tool_hang_ckpt5 results/tool_hang_ckpt3 7300 80 1e-4` with
# DATA=data/tool_hang_400.zarr (all 7,300 steps in 78 min, loss 0.0019): 8/30 DDPM-100 plain on validation seeds
# 200000-200029, stage 3 15/30, so stage 5 is not in the chain either.
# 2026-12-24 (session 30), tried and not kept: stage 5's design with 200 DART demos (seeds from 217, as stage 5's;
# the executed action perturbed by noise 0.1 on 30% of the steps, the expert's clean action recorded) in place of its
# 200 clean ones: `cp -r data/tool_hang.zarr data/tool_hang_dart.zarr`, then `$F collect tool_hang --episodes 200
# --noise 0.1 --noise-prob 0.3 --out data/tool_hang_dart.zarr --workers 2` (appends), then with
# DATA=data/tool_hang_dart.zarr `stage results/tool_hang_ckpt6 results/tool_hang_ckpt3 7300 80 1e-4` (6,939 steps in
# 80 min, loss 0.0136): DDPM-100 plain 22/60 on validation seeds 200000-200059, stage 3 24/60; the frame stood in
# 37 of the 60 episodes (stage 3: 59), the tool hung in 22 of those 37 (stage 3: 24 of 59). Not in the chain.
# 2026-12-24 (session 31): THREADS=2, alone; stage 6's design with DART only on the tool's phases (the frame's steps
# as the clean demos'), since stage 6's frame-phase noise cost the frame insertion (37/60). 200 kept of 238 seeds,
# 20 min; all 7,300 steps in 65.6 min, loss 0.0090; DDPM-100 plain 29/60 on validation seeds 200000-200059 (stage 3
# 24/60; the frame stood in 58): kept, the best on validation so far, though within the noise of stage 3.
TOOL=data/tool_hang_tool.zarr
add_demos "$DATA" "$TOOL" 200 --workers 2 --noise 0.1 --noise-prob 0.3 --noise-tool-only
DATA=$TOOL
stage results/tool_hang_ckpt7 results/tool_hang_ckpt3 7300 80 1e-4
# 2026-12-24 (session 32): THREADS=2, alone; 200 demos with the grasp on the tool's grip spread by up to 25 mm
# (`--grasp-spread 0.025`) added to stage 7's 400, so that the tool phase sees more than one grasp; lower lr, as a
# fine-tune of stage 7. 200 kept of 216 seeds (93%), 19 min; all 6,500 steps in 62.0 min, loss 0.0071; DDPM-100
# plain 32/60 on validation seeds 200000-200059 (stage 7 29/60, sign p = 0.66): kept, the first at 0.50 on validation;
# on the test seeds 100000-100049, 17/50 (34%), so still in training.
GRASP=data/tool_hang_grasp.zarr
add_demos "$DATA" "$GRASP" 200 --workers 2 --grasp-spread 0.025
DATA=$GRASP
stage results/tool_hang_ckpt8 results/tool_hang_ckpt7 6500 70 5e-5
$F convert "${STAGES[-1]}" checkpoints/tool_hang/in_training --half
join_logs checkpoints/tool_hang/in_training/train_log.csv
