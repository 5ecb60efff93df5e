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
V=(--variant max_scored=2 --variant max_scored=4 --variant recent_only=true --variant recent_only=true,max_scored=2
   --variant action_steps=2 --variant action_steps=2,recent_only=true,max_scored=2)
for env in $ENVS; do
  .venv/bin/falcon bench frontier "$env" --seed 200000 "${V[@]}" --out "$OUT" --summaries "$OUT" --md "$OUT/LEVERS.md" \
    --workers "$WORKERS" --threads "$THREADS"
done
