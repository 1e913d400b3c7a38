#!/usr/bin/env bash
# Several queue.sh queues side by side on one GPU within one device call, each with its own log:
#
#   QUEUES="forward_fast velocity|forward smooth" TESTS=1 CALL_SECONDS=570 bash train/gpu/queues.sh
#
# Queues are separated by '|'; queue i logs to $OUT/log_i.txt. TESTS=1 also runs run.sh's test stage beside them
# ($OUT/test_log.txt). Side by side pays only for runs that leave the card idle (4096 envs: 213k samples/s
# against 514k at 16384, docs/benchmarks.md). A 16384-env run fills it: beside a 4096-env run on an H100 the two
# made 438k samples/s together, where one after the other would have taken 6 % less time (docs/benchmarks.md,
# fourth session). So queue 16384-env configs in one queue, and run.sh alone to report a config's speed.
# The project must be installed already (SKIP_INSTALL is set for every run: two installs at once race).
set -uo pipefail
: "${OUT:?set OUT to the output folder}"
: "${QUEUES:?set QUEUES to queues of configs separated by |}"
# CALL_STARTED: the call's start (epoch seconds), when steps before this script (an install) count against
# CALL_SECONDS too; e.g. `CALL_STARTED=$(date +%s)` as the call's first command (2026-12-23: without it, an
# installing call given 575 s ran past its 600 s limit, and the runs came back without their last iterations).
started=${CALL_STARTED:-$(date +%s)}
CALL_SECONDS=${CALL_SECONDS:-570}
export SKIP_INSTALL=1

if [ -n "${TESTS:-}" ]; then
  LOG=$OUT/test_log.txt STAGES=test TEST_TIMEOUT=${TEST_TIMEOUT:-300} bash train/gpu/run.sh >/dev/null 2>&1 &
fi
IFS='|' read -ra queues <<<"$QUEUES"
for i in "${!queues[@]}"; do
  left=$(( CALL_SECONDS - ($(date +%s) - started) ))
  CALL_STARTED= LOG=$OUT/log_$i.txt QUEUE=${queues[$i]} CALL_SECONDS=$left bash train/gpu/queue.sh >"/tmp/queue_$i.txt" 2>&1 &
done
wait
for i in "${!queues[@]}"; do echo "== queue $i (${queues[$i]}):"; grep '^==' "/tmp/queue_$i.txt"; done
[ -n "${TESTS:-}" ] && grep -E "passed|failed|error|max \|obs" "$OUT/test_log.txt" | tail -8
echo "== queues: $(( $(date +%s) - started )) s"
