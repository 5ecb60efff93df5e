#!/usr/bin/env bash
# The measurements behind checkpoints/README.md (PushT): the expert, then plain vs Falcon (the checkpoint's
# recommended parameters) for each solver on the 50 test seeds 100000-100049, then the two plots.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p results
.venv/bin/falcon expert pusht --episodes 100 | tee results/pusht_expert.txt
for solver in ddpm ddim dpmsolver; do
  .venv/bin/falcon eval pusht --solver "$solver" --compare --episodes 50 --json "results/pusht_$solver.json" \
    | tee "results/pusht_$solver.txt"
done
.venv/bin/falcon plot diversity pusht --out results/pusht_diversity.png
.venv/bin/falcon plot starts pusht --out results/pusht_starts.png
