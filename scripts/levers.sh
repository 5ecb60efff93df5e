#!/usr/bin/env bash
# Issue 18's search for a reuse scheme above the plain frontier: the frontier of each env on VALIDATION seeds
# (200000+), with the CPU-aware levers as extra Falcon points on every base solver. Choose on these; then run the
# chosen variant once on the test seeds (falcon bench frontier ENV --variant ... : benchmarks/, BENCHMARKS.md).
# Resumable (results/levers/); env by env: ENVS="lift" bash scripts/levers.sh. WORKERS, THREADS override.
set -euo pipefail
cd "$(dirname "$0")/.."
ENVS=${ENVS:-pusht blockpush lift can square}
WORKERS=${WORKERS:-2}
THREADS=${THREADS:-1}
OUT=results/levers
mkdir -p "$OUT"
# On every base (DDPM-100, DDIM-16, DPM-Solver++-16): the smaller scoring calls and replanning. On few-step bases only
# (Lift's test-seed frontier: plain 2-step solvers already succeed, so reuse must pay below 16 steps to count).
V=(--variant max_scored=2 --variant max_scored=4 --variant recent_only=true --variant recent_only=true,max_scored=2
   --variant action_steps=2 --variant action_steps=2,recent_only=true,max_scored=2
   --variant base=dpmsolver++-4 --variant base=dpmsolver++-8 --variant base=dpmsolver++-8,max_scored=2
   --variant base=ddim-8,max_scored=2)
for env in $ENVS; do
  .venv/bin/falcon bench frontier "$env" --seed 200000 "${V[@]}" --out "$OUT" --summaries "$OUT" --md "$OUT/LEVERS.md" \
    --workers "$WORKERS" --threads "$THREADS"
done
