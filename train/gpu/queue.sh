#!/usr/bin/env bash
# Train several configs one after the other within one device call, each resumed where the last call left it:
#
#   QUEUE="forward_fast heldout hardware" CALL_SECONDS=570 bash train/gpu/queue.sh
#
# A run that has reached its config's iterations is skipped without building its env, so the next call (on the
# same warm machine, which keeps .gpu_run/) goes on with the first unfinished one. Each run goes through
# run.sh's train stage and comes back as $OUT/run_CONFIG.tar.gz, its latest checkpoint inside.
set -uo pipefail
: "${OUT:?set OUT to the output folder}"
: "${QUEUE:?set QUEUE to the configs to train, in order}"
# CALL_STARTED: the call's start (epoch seconds), when steps before this script (an install) count against
# CALL_SECONDS too; e.g. `CALL_STARTED=$(date +%s)` as the call's first command (2026-12-23: without it, an
# installing call given 575 s ran past its 600 s limit, and the runs came back without their last iterations).
started=${CALL_STARTED:-$(date +%s)}
CALL_SECONDS=${CALL_SECONDS:-570}
MIN_TRAIN_SECONDS=${MIN_TRAIN_SECONDS:-120}   # less than this left: do not start another run (set-up takes ~40 s)

run_finished() {  # 0 when .gpu_run/$1's latest checkpoint is its config's last iteration
  python3 - "$1" <<'PY'
import json, pathlib, sys
run = pathlib.Path(".gpu_run") / sys.argv[1]
try:
    done = json.loads((run / "checkpoint_latest.json").read_text())["iteration"]
    total = json.loads((run / "config.json").read_text())["derived"]["max_iterations"]
except (OSError, KeyError, ValueError):
    sys.exit(1)
print(f"== {run}: {done} of {total} iterations")
sys.exit(0 if done >= total else 1)
PY
}

for config in $QUEUE; do
  if run_finished "${config//\//_}"; then echo "== $config: finished, next"; continue; fi
  left=$(( CALL_SECONDS - ($(date +%s) - started) ))
  [ "$left" -gt $(( MIN_TRAIN_SECONDS + ${EVAL_SECONDS:-15} )) ] || { echo "== $left s left: $config waits for the next call"; break; }
  STAGES=train CONFIG=$config CALL_SECONDS=$left EVAL_SECONDS=${EVAL_SECONDS:-15} bash train/gpu/run.sh
done
echo "== queue: $(( $(date +%s) - started )) s"
