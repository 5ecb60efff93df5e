#!/usr/bin/env bash
# The full benchmark behind BENCHMARKS.md: five arms x three solvers on the bundled checkpoints, the ablations,
# then the report again (instant: it resumes from the episode logs) so that it includes the ablation tables.
# Every step resumes from its episode log, so an interrupted run can simply be started again.
# Usage: bash scripts/bench.sh   (WORKERS, THREADS, ENVS, EPISODES, ABL_EPISODES override the defaults)
set -euo pipefail
cd "$(dirname "$0")/.."
WORKERS=${WORKERS:-2}
THREADS=${THREADS:-1}
ENVS=${ENVS:-lift can square pusht}
EPISODES=${EPISODES:-50}
ABL_EPISODES=${ABL_EPISODES:-20}  # BENCHMARKS.md: 20 seeds per ablation value
F=.venv/bin/falcon
P="--workers $WORKERS --threads $THREADS"
# shellcheck disable=SC2086
$F bench $ENVS --episodes "$EPISODES" $P
# the paper's ablations: epsilon on Square (as its Fig. 5), the selection mechanism, delta and the cheaper
# scoring call (score_stride) on PushT with DDIM-16, where the scoring call weighs most against the steps saved
$F bench ablate square --param epsilon --values 0.01,0.03,0.05,0.1,0.2 --solver ddpm --episodes "$ABL_EPISODES" $P
$F bench ablate square --param selection --solver ddpm --episodes "$ABL_EPISODES" $P
$F bench ablate pusht --param delta --values 0,0.05,0.1,0.2,0.5 --solver ddim --episodes "$ABL_EPISODES" $P
$F bench ablate pusht --param score_stride --values 1,2,4,8 --solver ddim --episodes "$ABL_EPISODES" $P
# shellcheck disable=SC2086
$F bench $ENVS --episodes "$EPISODES" $P
