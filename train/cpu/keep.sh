#!/usr/bin/env bash
# Keep a CPU run resumable on the next machine: its config and latest checkpoint (actor, critic, Adam's moments)
# go to train/cpu/resume/NAME, replacing what was there. A run folder under runs/ goes with the machine, and a
# policy file alone does not continue well (docs/results.md, "Continuing the committed file instead of its run").
#   bash train/cpu/keep.sh runs/RUN NAME
# The next session:
#   cp -r train/cpu/resume/NAME runs/NAME
#   OMP_NUM_THREADS=1 .venv/bin/torchrun --nproc-per-node 2 -m manyquad.cli train --resume runs/NAME --time-limit S
# One checkpoint is 4.7 MB: keep one per run, since a GPU call carries the repo and one staging part in 64 MiB
# (train/gpu/resplit.sh makes the parts smaller).
set -euo pipefail
run=${1:?usage: keep.sh RUN_DIR NAME}
name=${2:?usage: keep.sh RUN_DIR NAME}
latest=$run/checkpoint_latest.json
[ -f "$latest" ] || { echo "keep.sh: $latest not found (not a run folder, or no checkpoint yet)" >&2; exit 2; }
# The checkpoint --resume would take (the pointer's, or a newer file if the run died between file and pointer).
checkpoint=$(${PYTHON:-.venv/bin/python} -c "import sys
from manyquad.training.checkpoint import latest_checkpoint
path = latest_checkpoint(sys.argv[1])
sys.exit(f'keep.sh: no checkpoint file in {sys.argv[1]}') if path is None else print(path)" "$run")
dest=train/cpu/resume/$name
rm -rf "$dest"
mkdir -p "$dest"
cp "$run/config.json" "$latest" "$checkpoint" "$dest/"
echo "keep.sh: $dest holds $(basename "$checkpoint") ($(du -h "$checkpoint" | cut -f1)); resume with: cp -r $dest runs/$name"
