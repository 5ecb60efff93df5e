#!/usr/bin/env bash
# How the bundled PushT checkpoint's recommended Falcon parameters were chosen: candidate settings on
# validation seeds 200000-200029 (disjoint from the demo seeds and from the test seeds 100000-100049 that
# the model card reports), each beside the plain solver on the same seeds. Results in results/tune/.
set -euo pipefail
cd "$(dirname "$0")/.."
CKPT=${CKPT:-checkpoints/pusht}
N=${N:-30}
SEED=${SEED:-200000}
mkdir -p results/tune
run() {  # name, then falcon eval options; a finished run is kept
  local name=$1; shift
  [ -f "results/tune/$name.json" ] && return 0
  .venv/bin/falcon eval pusht --ckpt "$CKPT" --episodes "$N" --seed "$SEED" --json "results/tune/$name.json" "$@"
}
run ddpm_plain --solver ddpm --no-falcon
run ddpm_literal --solver ddpm --epsilon 0.05 --delta 0.1 --k-min 10 --kappa 1 --no-shift
run ddpm_shift --solver ddpm --epsilon 0.05 --delta 0.1 --k-min 10 --kappa 1 --shift
run ddpm_shift_k30 --solver ddpm --epsilon 0.05 --delta 0.1 --k-min 30 --kappa 1 --shift
run ddpm_literal_k30 --solver ddpm --epsilon 0.05 --delta 0.1 --k-min 30 --kappa 1 --no-shift
[ "${STAGE2:-1}" = 1 ] || exit 0
run ddpm_shift_k20 --solver ddpm --epsilon 0.05 --delta 0.1 --k-min 20 --kappa 1 --shift
run ddim_plain --solver ddim --no-falcon
run ddim_literal --solver ddim --epsilon 0.05 --delta 0.1 --k-min 10 --kappa 1 --no-shift
run ddim_shift_k30 --solver ddim --epsilon 0.05 --delta 0.1 --k-min 30 --kappa 1 --shift
run ddim_shift_k50 --solver ddim --epsilon 0.05 --delta 0.1 --k-min 50 --kappa 1 --shift
run ddim_shift_k70 --solver ddim --epsilon 0.05 --delta 0.1 --k-min 70 --kappa 1 --shift
run ddim_shift_k50_eps03 --solver ddim --epsilon 0.03 --delta 0.1 --k-min 50 --kappa 1 --shift
run dpm_plain --solver dpmsolver --no-falcon
run dpm_literal --solver dpmsolver --epsilon 0.05 --delta 0.1 --k-min 10 --kappa 1 --no-shift
run dpm_shift_k30 --solver dpmsolver --epsilon 0.05 --delta 0.1 --k-min 30 --kappa 1 --shift
run dpm_shift_k50 --solver dpmsolver --epsilon 0.05 --delta 0.1 --k-min 50 --kappa 1 --shift
run dpm_shift_k70 --solver dpmsolver --epsilon 0.05 --delta 0.1 --k-min 70 --kappa 1 --shift
.venv/bin/python - <<'PY'
import json, pathlib
for p in sorted(pathlib.Path("results/tune").glob("*.json")):
    s = json.loads(p.read_text())["runs"][0]["summary"]
    print(f"{p.stem:<20} score {s['mean_score']:.3f} success {s['success_rate']:.0%} NFE {s['nfe_mean']:.1f} "
          f"latency {s['latency_ms_mean']:.0f} ms")
PY
