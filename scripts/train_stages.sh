# Sourced by the staged training recipes (blockpush.sh, kitchen.sh, transport.sh, tool_hang.sh): `add_demos` for each
# collect, one `stage` per `falcon train` run, each continuing the last with a fresh optimizer (`--init`). Needs F
# (the falcon command) and ENV set, then DATA and THREADS before the first stage; TRAIN_ARGS (an array) goes to every
# stage.
# add_demos SRC DEST EPISODES [COLLECT_ARGS...]: DEST = a copy of SRC ('' for none) with `falcon collect $ENV --episodes
# EPISODES COLLECT_ARGS` appended; skipped when DEST exists. Built as DEST.part and moved to DEST only once the collect
# has written, so an interrupted collect (or a copy that never got its demos) is not taken for done on a rerun.
add_demos() {
  local src=$1 dest=$2 episodes=$3
  shift 3
  [ -d "$dest" ] && return 0
  rm -rf "$dest.part"
  if [ -n "$src" ]; then cp -r "$src" "$dest.part"; fi
  $F collect "$ENV" --episodes "$episodes" --out "$dest.part" "$@"
  mv "$dest.part" "$dest"
}
STAGES=()  # the stages' output directories, in order (the last one is converted, join_logs joins their logs)
# stage OUT INIT STEPS MINUTES LR [FIRST_ARGS...]: train into OUT from INIT ('' for none: FIRST_ARGS, the first
# stage's architecture, apply; --init carries it on); skipped when OUT already holds a finished run.
stage() {
  local out=$1 init=$2 steps=$3 minutes=$4 lr=$5
  shift 5
  STAGES+=("$out")
  [ -f "$out/train_summary.json" ] && return 0
  local start=("$@")
  [ -n "$init" ] && start=(--init "$init")
  $F train "$ENV" --data "$DATA" --out "$out" "${TRAIN_ARGS[@]}" "${start[@]}" \
    --steps "$steps" --minutes "$minutes" --lr "$lr" --threads "$THREADS"
}
# join_logs DEST: one training log for the chain in DEST: the stage, the step and seconds counted from the first
# stage's start.
join_logs() {
  .venv/bin/python - "$1" "${STAGES[@]}" <<'PY'
import csv
import json
import sys
dest, runs = sys.argv[1], sys.argv[2:]
rows, step0, sec0 = [], 0, 0.0
for i, run in enumerate(runs, 1):
    with open(f"{run}/train_log.csv") as f:
        part = list(csv.DictReader(f))
    for r in part:
        rows.append([i, int(r["step"]) + step0, r["loss"], r["lr"], round(float(r["elapsed_s"]) + sec0, 1)])
    with open(f"{run}/train_summary.json") as f:  # the stage's last step, which the log rows may not reach
        step0, sec0 = step0 + json.load(f)["steps"], rows[-1][4]
with open(dest, "w", newline="") as f:
    csv.writer(f).writerows([["stage", "step", "loss", "lr", "elapsed_s"], *rows])
print(f"{dest}: {len(rows)} rows, {step0} steps, {sec0 / 60:.0f} min")
PY
}
