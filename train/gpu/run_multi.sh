#!/usr/bin/env bash
# Training over the GPUs of one host with torchrun: every rank simulates its share of every
# robot's envs on its own GPU; rsl-rl averages the gradients (NCCL); rank 0 logs and checkpoints.
#
#   GPUS=4 CONFIG=paper CALL_SECONDS=540 bash train/gpu/run_multi.sh
#
# On the GPU machine, start with `source .gpu/install.sh` (../shared/gpu/README.md). Resumes from
# .gpu_run/run_multi when it holds a checkpoint. Writes the log and samples/s under $OUT.
set -uo pipefail
: "${OUT:?set OUT to the output folder}"
GPUS=${GPUS:-$(nvidia-smi -L | wc -l)}
CONFIG=${CONFIG:-paper}
CALL_SECONDS=${CALL_SECONDS:-540}
RUN=.gpu_run/run_multi
export PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0  # NVLink multicast stays off (device tool's KINDS.md)
exec > >(tee -a "$OUT/log_multi_$GPUS.txt") 2>&1

python3 -m pip install -q --no-deps --no-build-isolation --no-index -e . || exit 1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader | tee "$OUT/cards.txt"
mkdir -p .gpu_run
if [ -f "$RUN/checkpoint_latest.json" ]; then
  source_args=(--resume "$RUN")
else
  source_args=(--config "train/configs/$CONFIG.toml" --run-dir "$RUN")
fi
# The config's envs are the whole run's: each of the $GPUS ranks simulates 1/$GPUS of them.
torchrun --standalone --nproc-per-node "$GPUS" -m manyquad.cli train "${source_args[@]}" --device cuda \
  --time-limit $((CALL_SECONDS - 60)) --check-sync
grep -E '^it [0-9]+' "$OUT/log_multi_$GPUS.txt" | tail -5
