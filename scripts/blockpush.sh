#!/usr/bin/env bash
# The bundled BlockPush checkpoint, end to end (about 4 h of training on the 2-core CPU box):
# 1000 oracle demos + 1000 DART-perturbed ones, a 1.1M-parameter UNet on absolute actions trained in five stages
# (each continues the last with a fresh optimizer and a lower learning rate: the chain it was made by), then the
# fp16 copy in checkpoints/blockpush with T_a = TA executed actions per chunk (chosen on validation seeds).
# Usage: bash scripts/blockpush.sh   Steps already done are kept. Env: THREADS (training, default 2), TA (default 2).
# The stages stop at their --minutes budgets, so a rerun on another machine stops at other step counts.
set -euo pipefail
cd "$(dirname "$0")/.."
THREADS=${THREADS:-2}
TA=${TA:-2}
F=.venv/bin/falcon
ENV=blockpush
TRAIN_ARGS=(--abs-action)
# shellcheck source=scripts/train_stages.sh
source scripts/train_stages.sh
add_demos "" data/blockpush.zarr 1000
DATA=data/blockpush_dart.zarr  # a copy of the clean demos with the perturbed ones appended (the zarr records the noise)
add_demos data/blockpush.zarr "$DATA" 1000 --seed 2000 --noise 0.01
stage results/bp_abs "" 14000 28 5e-4 --down-dims 32,64,128 --embed-dim 32
stage results/bp_abs2 results/bp_abs 10000 19 2e-4
stage results/bp_abs3 results/bp_abs2 9500 18 1.5e-4
stage results/bp_abs4 results/bp_abs3 42000 85 1.5e-4
stage results/bp_abs5 results/bp_abs4 41000 92 1e-4
$F convert "${STAGES[-1]}" checkpoints/blockpush --half --action-steps "$TA"
# The recommended Falcon parameters of the bundled checkpoint, as chosen on validation seeds 200000-200019 with the
# former scripts/tune.sh grid (N=20; in the repository up to commit 315ab38). `falcon tune blockpush --write` is the
# way to choose them now.
.venv/bin/python - checkpoints/blockpush/config.json <<'PY'
import json
import sys
path = sys.argv[1]
config = json.load(open(path))
common = {"epsilon": 0.05, "delta": 0.1, "buffer_size": 50, "kappa": 1, "dist": "rms", "shift": True, "score_stride": 1}
config["falcon"] = {s: {**common, "k_min": k} for s, k in (("ddpm", 10), ("ddim", 30), ("dpmsolver++", 30))}
open(path, "w").write(json.dumps(config, indent=1) + "\n")
PY
join_logs checkpoints/blockpush/train_log.csv
