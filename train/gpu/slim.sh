#!/usr/bin/env bash
# Shrink the working tree a device call carries, so that one staged part of 56 MiB (../shared/gpu/stage.sh's
# size) fits beside it in the call's 64 MiB: the policies, figures, resume and start checkpoints (about 46 MiB)
# leave the working tree through git's sparse checkout and come back with `off`. Of them the GPU run reads only
# train/gpu/resume/ (a run committed there resumes from it: with it left out, run.sh refuses that run by name) and
# train/gpu/init/ (a start checkpoint an INIT_FROM names).
# Seen on an H100 (2026-12-22): with it on, the call's checkout held none of those files (3 MiB travelled), and
# the three staging calls of stage.sh's 56 MiB parts went through, the third installing and training.
#   bash train/gpu/slim.sh on            # before the device calls
#   bash train/gpu/slim.sh on RUN        # the same, but train/gpu/resume/RUN/ stays (a run's 4.6 MiB fit
#                                        # beside the 49 MiB third part, so the installing call resumed it, 2026-12-23)
#   bash train/gpu/slim.sh on PATH       # the same, but the committed file PATH stays: before the third staging
#                                        # call, a start checkpoint of train/gpu/init/ (4.8 MiB) for INIT_FROM
#   bash train/gpu/slim.sh off           # after them (or before a call that resumes from train/gpu/resume/)
# Nothing is deleted from git: `git status` stays clean while it is on.
set -euo pipefail
case "${1:-}" in
  on)
    keep=()
    for run in "${@:2}"; do
      if [[ $run == */* ]]; then  # a committed file, e.g. a start checkpoint under train/gpu/init/
        git cat-file -e "HEAD:$run" 2>/dev/null || { echo "slim: no committed file $run" >&2; exit 2; }
        keep+=("/$run")
        continue
      fi
      [ -d "train/gpu/resume/$run" ] || git cat-file -e "HEAD:train/gpu/resume/$run" 2>/dev/null \
        || { echo "slim: no committed run train/gpu/resume/$run" >&2; exit 2; }
      keep+=("/train/gpu/resume/$run/")  # a later pattern wins: this run comes back
    done
    git sparse-checkout set --no-cone '/*' '!/policies/' '!/docs/figures/' '!/train/cpu/resume/' '!/train/gpu/resume/' \
      '!/train/gpu/init/' "${keep[@]}"
    ;;
  off)
    git sparse-checkout disable
    ;;
  *)
    echo "usage: bash train/gpu/slim.sh on [RESUME_RUN...] | off" >&2
    exit 2
    ;;
esac
echo "slim: $1; tracked files in the working tree: $(git ls-files -z | xargs -0 -r du -ck 2>/dev/null | tail -1 | cut -f1) KiB"
