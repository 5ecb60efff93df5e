#!/usr/bin/env bash
# The measurements behind BENCHMARKS.md's "Paper protocol" and "Frontier" sections: the recommended Falcon arm in
# both protocols (DDPM-100; MetaWorld: the paper's DDIM-10), then the compute frontier env by env. Every step
# resumes from its episode log (results/protocol/, results/frontier/), so an interrupted run is simply started again.
# Usage: bash scripts/frontier.sh [protocol|frontier|all]   (WORKERS, THREADS, ENVS, MW_TASKS override the defaults)
set -euo pipefail
cd "$(dirname "$0")/.."
STAGE=${1:-all}
WORKERS=${WORKERS:-2}
THREADS=${THREADS:-1}
ENVS=${ENVS:-pusht blockpush lift can square}
[ -n "${MW_TASKS:-}" ] || MW_TASKS=$(.venv/bin/python -c 'from envs.metaworld import BENCHMARK_TASKS as t; print(*t)')
F=.venv/bin/falcon
P="--workers $WORKERS --threads $THREADS"
if [ "$STAGE" != frontier ]; then
  # shellcheck disable=SC2086
  $F bench protocol $ENVS $P
  for t in $MW_TASKS; do
    # shellcheck disable=SC2086
    $F bench protocol "metaworld/$t" --solver ddim --steps 10 $P
  done
fi
if [ "$STAGE" != protocol ]; then
  for env in $ENVS; do
    # shellcheck disable=SC2086
    $F bench frontier "$env" $P
  done
fi
