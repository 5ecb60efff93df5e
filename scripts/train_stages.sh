# Sourced by the staged training recipes (blockpush.sh, kitchen.sh): one `stage` per `falcon train` run, each
# continuing the last with a fresh optimizer (`--init`). Needs F (the falcon command), ENV, DATA and THREADS set;
# TRAIN_ARGS (an array) goes to every stage.
STAGES=()  # the stages' output directories, in order (the last one is converted; blockpush.sh joins their logs)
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
