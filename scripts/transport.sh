#!/usr/bin/env bash
# The Transport checkpoint, end to end: 200 scripted-expert demos (the two-arm expert, seeds from 0, failed seeds
# skipped), the Can-size ConditionalUnet1D (64/128/256) on 59-dim observations and 14-dim actions trained in stages
# (each continues the last with a fresh optimizer and its own cosine schedule), each stage's fp16 copy in
# checkpoints/transport/in_training until the checkpoint reaches its target (DDPM-100 plain >= 0.80 on the test
# seeds), then in checkpoints/transport.
# Usage: bash scripts/transport.sh   Steps already done are kept. Env: THREADS (training, default 2).
# The stages stop at their --minutes budgets, so a rerun on another machine stops at other step counts. A session
# that continues the training without the earlier stages' results/ runs the next stage by hand, with
# --init checkpoints/transport/in_training, and appends it here.
set -euo pipefail
cd "$(dirname "$0")/.."
THREADS=${THREADS:-2}
F=.venv/bin/falcon
ENV=transport
TRAIN_ARGS=()
# shellcheck source=scripts/train_stages.sh
source scripts/train_stages.sh
DATA=data/transport.zarr
add_demos "" "$DATA" 200
# 2026-12-22: THREADS=1 (a `falcon tune` used the other core); stopped by its budget
stage results/transport_ckpt "" 12000 70 3e-4
# 2026-12-22 (session 21): THREADS=1 (a `falcon tune` used the other core); stopped by its budget
stage results/transport_ckpt2 results/transport_ckpt 3400 110 3e-4
# 2026-12-22 (session 22): THREADS=1 (a `falcon tune` used the other core)
stage results/transport_ckpt3 results/transport_ckpt2 3400 100 3e-4
$F convert "${STAGES[-1]}" checkpoints/transport/in_training --half
join_logs checkpoints/transport/in_training/train_log.csv
