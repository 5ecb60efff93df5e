#!/usr/bin/env bash
# The measurements behind checkpoints/README.md for one env: the expert, then plain vs Falcon (the checkpoint's
# recommended parameters) for each solver on the 50 test seeds 100000-100049, the committed summary
# checkpoints/ENV/scores.json and the score table it renders into checkpoints/README.md, then the env's plots.
# Usage: bash scripts/modelcard.sh ENV (pusht, blockpush, lift, can or square). Raw output in results/ENV_*.
# SKIP_EXPERT=1 skips the expert run, SKIP_PLOTS=1 the plots.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=${1:-pusht}
WORKERS=${WORKERS:-2}
mkdir -p results
SLUG=${ENV//\//-}
[ -n "${SKIP_EXPERT:-}" ] || .venv/bin/falcon expert "$ENV" --episodes 100 --workers "$WORKERS" \
  | tee "results/${SLUG}_expert.txt"
for solver in ddpm ddim dpmsolver; do
  .venv/bin/falcon eval "$ENV" --solver "$solver" --compare --episodes 50 --workers "$WORKERS" --threads 1 \
    --json "results/${SLUG}_$solver.json" \
    | tee "results/${SLUG}_$solver.txt"
done
.venv/bin/python -m falcon_cli.model_card summarize "$ENV" results/"${SLUG}"_{ddpm,ddim,dpmsolver}.json \
  --command "falcon eval $ENV --solver S --compare --episodes 50 --workers $WORKERS --threads 1 (S: ddpm, ddim, dpmsolver)"
.venv/bin/python -m falcon_cli.model_card render
[ -n "${SKIP_PLOTS:-}" ] && exit 0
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
