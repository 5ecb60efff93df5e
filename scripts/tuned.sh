#!/usr/bin/env bash
# The test-seed check of a checkpoint tuned by `falcon tune ENV --write`: its tuned configuration (what `falcon eval
# ENV` now runs by default) and the hand-tuned default it replaced (the tuning reference's solver, DDPM-100 unless
# tuned with --reference, + Falcon with the checkpoint's recommended parameters), on the same 50 test seeds the same
# day (wall-clock is compared, so nothing else should run), then checkpoints/ENV/tuned.json and the model card's
# tuned table. ENV may be metaworld/TASK.
# Usage: bash scripts/tuned.sh ENV   Raw output in results/ENV_tuned.json and results/ENV_hand.json.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=${1:?usage: bash scripts/tuned.sh ENV}
WORKERS=${WORKERS:-2}
mkdir -p results
SLUG=${ENV//\//-}
COMMON=(--episodes 50 --workers "$WORKERS" --threads 1)
# the hand-tuned default is the tuning reference's solver with Falcon on ("ddpm-100 plain, T_a 2" -> ddpm, 100)
REF=$(.venv/bin/python -c "import json,sys; print(json.load(open(sys.argv[1]))['tuning']['reference'].split()[0])" \
  "checkpoints/$ENV/config.json")
HAND=(--solver "${REF%-*}" --steps "${REF##*-}" --falcon)
.venv/bin/falcon eval "$ENV" "${COMMON[@]}" --json "results/${SLUG}_tuned.json" | tee "results/${SLUG}_tuned.txt"
.venv/bin/falcon eval "$ENV" "${HAND[@]}" "${COMMON[@]}" --json "results/${SLUG}_hand.json" \
  | tee "results/${SLUG}_hand.txt"
.venv/bin/python -m falcon_cli.model_card tuned "$ENV" "results/${SLUG}_tuned.json" "results/${SLUG}_hand.json" \
  --command "falcon eval $ENV ${COMMON[*]} (tuned: no --solver; hand-tuned: ${HAND[*]})"
.venv/bin/python -m falcon_cli.model_card render
