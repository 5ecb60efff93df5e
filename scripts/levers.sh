#!/usr/bin/env bash
# Issue 18's search for a reuse scheme above the plain frontier: the frontier of each env on VALIDATION seeds
# (200000+), with the CPU-aware levers as extra Falcon points. Choose on these; then run the chosen variant once on
# the test seeds (falcon bench frontier ENV --variant ... : benchmarks/, BENCHMARKS.md).
# The validation summaries and their report go to benchmarks/levers/ (committed: BENCHMARKS.md's "What we tried"
# reads them); the episode logs to results/levers/ (resumable). Env by env: ENVS="pusht" bash scripts/levers.sh.
# WORKERS, THREADS, BASES override.
set -euo pipefail
cd "$(dirname "$0")/.."
ENVS=${ENVS:-pusht blockpush lift can square}
WORKERS=${WORKERS:-2}
THREADS=${THREADS:-1}
OUT=results/levers
SUMMARIES=benchmarks/levers
mkdir -p "$OUT" "$SUMMARIES"
# Levers on the 16-step bases: smaller scoring calls (max_scored, recent_only) and replanning (T_a 2); Falcon on
# few-step bases, where the test-seed frontiers put the cheapest plain points that succeed (reuse must pay there).
V=(--variant max_scored=2 --variant recent_only=true --variant recent_only=true,max_scored=2
   --variant base=ddim-16,action_steps=2 --variant base=ddim-16,action_steps=2,recent_only=true,max_scored=2
   --variant base=dpmsolver++-4 --variant base=dpmsolver++-4,recent_only=true
   --variant base=dpmsolver++-8 --variant base=dpmsolver++-8,recent_only=true
   --variant base=ddim-8,recent_only=true --variant base=ddim-4)
for env in $ENVS; do
  # Falcon on DDPM-100 is left out where the best plain success is 98% or more (PushT, Lift, Can on the test seeds):
  # there it costs 3-15x the cheapest plain point with that success, and above it is out of reach (a point must
  # beat the best plain success by more than its CI half-width, 3.6 points at 50 of 50). BlockPush too: on the test
  # seeds its three DDPM-100 Falcon points scored 70-80% at 11-32 NFE per env step, 2-6x plain DDPM-10's 95% at 5.0
  # (above would need about 100%), and at T_a 2 they are the run's dearest points (an hour of both cores).
  # Square too: on the test seeds plain DPM-Solver++-4/6 reach 90-92% at 0.5-0.8 NFE per env step, its DDPM-100
  # Falcon points 88-92% at 7.5-10 (10-20x); above would need about 100%, and they cost 40 minutes of both cores.
  case "$env" in
    pusht | lift | can | blockpush | square) bases=${BASES:-ddim-16,dpmsolver++-16} ;;
    *) bases=${BASES:-ddpm-100,ddim-16,dpmsolver++-16} ;;
  esac
  .venv/bin/falcon bench frontier "$env" --seed 200000 --bases "$bases" "${V[@]}" --out "$OUT" \
    --summaries "$SUMMARIES" --md "$SUMMARIES/LEVERS.md" --workers "$WORKERS" --threads "$THREADS"
done
