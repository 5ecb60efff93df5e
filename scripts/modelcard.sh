#!/usr/bin/env bash
# The measurements behind checkpoints/README.md for one env: the expert, then plain vs Falcon (the checkpoint's
# recommended parameters) for each solver on the 50 test seeds 100000-100049, then the env's plots.
# Usage: bash scripts/modelcard.sh ENV (pusht | blockpush). Output in results/ENV_*.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=${1:-pusht}
WORKERS=${WORKERS:-2}
mkdir -p results
.venv/bin/falcon expert "$ENV" --episodes 100 --workers "$WORKERS" | tee "results/${ENV}_expert.txt"
for solver in ddpm ddim dpmsolver; do
  .venv/bin/falcon eval "$ENV" --solver "$solver" --compare --episodes 50 --workers "$WORKERS" \
    --json "results/${ENV}_$solver.json" \
    | tee "results/${ENV}_$solver.txt"
done
case "$ENV" in
  pusht)
    .venv/bin/falcon plot diversity pusht --out results/pusht_diversity.png
    .venv/bin/falcon plot starts pusht --out results/pusht_starts.png ;;
  blockpush)
    for solver in ddpm ddim dpmsolver; do
      .venv/bin/falcon plot modes blockpush --from-json "results/blockpush_$solver.json" \
        --out "results/blockpush_modes_$solver.png"
    done ;;
esac
