#!/usr/bin/env bash
# How a bundled checkpoint's recommended Falcon parameters are chosen: candidate settings on validation seeds
# 200000-200029 (disjoint from the demo seeds and from the test seeds 100000-100049 that the model card reports),
# each beside the plain solver on the same seeds. Usage: bash scripts/tune.sh ENV (pusht | blockpush | lift | can |
# square; the RoboMimic tasks run a shorter grid around the paper's defaults and larger thresholds).
# Results in results/tune/ENV/; a finished run is kept, so the script can be rerun to continue.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=${1:-pusht}
CKPT=${CKPT:-checkpoints/$ENV}
N=${N:-30}
SEED=${SEED:-200000}
WORKERS=${WORKERS:-2}
THREADS=${THREADS:-0}  # torch threads per worker (0: falcon's default; use 1 while a training shares the CPU)
OUT=results/tune/$ENV
mkdir -p "$OUT"
run() {  # name, then falcon eval options
  local name=$1; shift
  [ -f "$OUT/$name.json" ] && return 0
  .venv/bin/falcon eval "$ENV" --ckpt "$CKPT" --episodes "$N" --seed "$SEED" --json "$OUT/$name.json" --workers "$WORKERS" \
    $([ "$THREADS" = 0 ] || echo --threads "$THREADS") "$@"
}
F="--epsilon 0.05 --delta 0.1 --kappa 1"
R="--delta 0.1 --kappa 1 --k-min 10"
case "$ENV" in
blockpush)  # the bundled one was tuned with N=20 (T_a 2: short decisions, so the DDPM arms are long)
  run ddpm_plain --solver ddpm --no-falcon
  run ddpm_literal --solver ddpm $F --k-min 10 --no-shift
  run ddpm_shift --solver ddpm $F --k-min 10 --shift
  run ddpm_shift_k30 --solver ddpm $F --k-min 30 --shift
  run ddim_plain --solver ddim --no-falcon
  run ddim_literal --solver ddim $F --k-min 10 --no-shift
  run ddim_shift_k10 --solver ddim $F --k-min 10 --shift
  run ddim_shift_k30 --solver ddim $F --k-min 30 --shift
  run dpm_plain --solver dpmsolver --no-falcon
  run dpm_shift_k10 --solver dpmsolver $F --k-min 10 --shift
  run dpm_shift_k30 --solver dpmsolver $F --k-min 30 --shift
  ;;
lift|can|square)  # most informative first: stop early when time is short, rerun to continue
  run ddpm_plain --solver ddpm --no-falcon
  run ddpm_eps0.1 --solver ddpm --epsilon 0.1 $R --no-shift
  run ddim_plain --solver ddim --no-falcon
  run ddim_literal --solver ddim --epsilon 0.05 $R --no-shift
  run ddpm_literal --solver ddpm --epsilon 0.05 $R --no-shift
  run ddpm_eps0.2_shift --solver ddpm --epsilon 0.2 $R --shift
  run ddpm_eps0.2 --solver ddpm --epsilon 0.2 $R --no-shift
  run ddim_eps0.2_shift --solver ddim --epsilon 0.2 $R --shift
  ;;
*)
  run ddpm_plain --solver ddpm --no-falcon
  run ddpm_literal --solver ddpm $F --k-min 10 --no-shift
  run ddpm_shift --solver ddpm $F --k-min 10 --shift
  run ddpm_shift_k30 --solver ddpm $F --k-min 30 --shift
  run ddpm_literal_k30 --solver ddpm $F --k-min 30 --no-shift
  if [ "${STAGE2:-1}" = 1 ]; then
    run ddpm_shift_k20 --solver ddpm $F --k-min 20 --shift
    run ddim_plain --solver ddim --no-falcon
    run ddim_literal --solver ddim $F --k-min 10 --no-shift
    run ddim_shift_k30 --solver ddim $F --k-min 30 --shift
    run ddim_shift_k50 --solver ddim $F --k-min 50 --shift
    run ddim_shift_k70 --solver ddim $F --k-min 70 --shift
    run ddim_shift_k50_eps03 --solver ddim --epsilon 0.03 --delta 0.1 --kappa 1 --k-min 50 --shift
    run dpm_plain --solver dpmsolver --no-falcon
    run dpm_literal --solver dpmsolver $F --k-min 10 --no-shift
    run dpm_shift_k30 --solver dpmsolver $F --k-min 30 --shift
    run dpm_shift_k50 --solver dpmsolver $F --k-min 50 --shift
    run dpm_shift_k70 --solver dpmsolver $F --k-min 70 --shift
  fi
  ;;
esac
.venv/bin/python - "$OUT" <<'PY'
import json, pathlib, sys
for p in sorted(pathlib.Path(sys.argv[1]).glob("*.json")):
    s = json.loads(p.read_text())["runs"][0]["summary"]
    print(f"{p.stem:<20} score {s['mean_score']:.3f} success {s['success_rate']:.0%} NFE {s['nfe_mean']:.1f} "
          f"latency {s['latency_ms_mean']:.0f} ms")
PY
