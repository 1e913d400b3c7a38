#!/usr/bin/env bash
# The whole GPU job, on the GPU machine (one H100/H200, no package index): install, benchmark, train
# (resuming from the run carried in .gpu_run/), evaluate. Everything it writes goes under $OUT.
#
#   STAGES="test bench train eval" CONFIG=forward_fast CALL_SECONDS=570 bash train/gpu/run.sh
#
# Stages: test (the kernel tests and the env's CUDA tests on cuda:0), bench (manyquad bench at
# BENCH_ENVS, its training figure with BENCH_CONFIG's PPO if set, and the floor benchmarks of
# ../shared/gpu in the same call, so that ratios compare like with like), train (the CONFIG run in
# .gpu_run/CONFIG, resumed if one is there), eval (play the latest checkpoint).
#
# Before the staging calls, `bash train/gpu/slim.sh on` leaves the policies, figures and resume checkpoints out
# of the working tree (3 MiB instead of 44), so stage.sh's 56 MiB parts fit a call: 3 staging calls, not 9 of
# train/gpu/resplit.sh's 19 MiB; `slim.sh off` after them.
# Start each call with `source .gpu/install.sh` (../shared/gpu/README.md). A call may last 10 minutes:
# training stops itself in time (CALL_SECONDS) and leaves a checkpoint in .gpu_run/run; the next
# call on the same warm machine resumes from it (or carry .gpu_run/ to a fresh machine).
# A fresh machine compiles every CUDA kernel it loads (on an H200: 165 s of env set-up and an 86 s first iteration,
# against about 60 s in all on a warm one). Before the staging calls,
#   .venv/bin/python -m manyquad.training.cuda_cache CONFIG... -o .gpu/cuda_cache.tar.xz   (CPU, ~1 min, ~1 MiB)
# compiles the configs' kernels for sm_90 here; add ".gpu/cuda_cache.tar.xz" to the installing call's carry, and
# run.sh unpacks it into Warp's kernel cache (train/gpu/unpack_cuda_cache.sh).
set -uo pipefail
: "${OUT:?set OUT to the output folder}"
STAGES=${STAGES:-"test bench train eval"}
CALL_SECONDS=${CALL_SECONDS:-570}   # the call's budget: training gets what the other stages leave
EVAL_SECONDS=${EVAL_SECONDS:-60}    # kept back for evaluation and packing the results
started=$(date +%s)
BENCH_ENVS=${BENCH_ENVS:-"4096 8192 16384"}
FLOORS=${FLOORS:-"plain hetero prune ppo"}   # which floor benchmarks the bench stage runs
CONFIG=${CONFIG:-paper}
SEED=${SEED:-}                      # set: train with --seed SEED in .gpu_run/CONFIG_sSEED (to compare seeds)
MAX_ITERATIONS=${MAX_ITERATIONS:-}  # set: a new run goes this far (past the config's budget: train on)
KEEP_ITERATIONS=${KEEP_ITERATIONS:-}  # checkpoints that come back beside the latest, e.g. "1425" (the budget's)
INIT_FROM=${INIT_FROM:-}            # set: a new run starts from that checkpoint's weights (manyquad train --init-from)
RUN=${CONFIG//\//_}${SEED:+_s$SEED}   # experiments/NAME runs in .gpu_run/experiments_NAME
export PYTHONUNBUFFERED=1 NCCL_NVLS_ENABLE=0
log=${LOG:-$OUT/log.txt}           # LOG: another file, for a second run.sh beside this one
exec > >(tee -a "$log") 2>&1

# Install the project itself (SKIP_INSTALL=1: done already, e.g. by a run.sh beside this one; two at once race);
# if the machine's setuptools is too old to build it, lay the package out by hand.
if [ -z "${SKIP_INSTALL:-}" ] && ! python3 -m pip install -q --no-deps --no-build-isolation --no-index -e .; then
  rm -rf /tmp/mq && mkdir -p /tmp/mq && cp -r src/manyquad /tmp/mq/ && cp -r kernels /tmp/mq/manyquad/kernels \
    && cp -r assets_usd /tmp/mq/manyquad/assets && export PYTHONPATH=/tmp/mq:$PYTHONPATH
fi
manyquad() { python3 -m manyquad.cli "$@"; }
bash train/gpu/unpack_cuda_cache.sh   # the CUDA binaries compiled on the CPU machine, if the call carried them
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$OUT/card.txt"

for stage in $STAGES; do
  case $stage in
    test)
      echo "== pytest on cuda:0: kernels against numpy, the env's graph, CUDA vs CPU, NaN guard"
      MANYQUAD_TEST_DEVICE=cuda:0 timeout "${TEST_TIMEOUT:-240}" python3 -m pytest -q -s -p no:cacheprovider -m "not slow" \
        tests/kernels tests/test_env_cuda.py
      echo "== pytest exit $?"
      echo "== pytest -m gpu: the device PPO update on CUDA (syncs per update, against rsl-rl's)"
      timeout 120 python3 -m pytest -q -s -p no:cacheprovider -m gpu tests/training/test_device_ppo.py
      echo "== pytest gpu exit $?"
      ;;
    bench)
      kernels=(${BENCH_KERNELS---kernels})  # kernel-vs-solver timing at the first size only (BENCH_KERNELS= skips it)
      for n in $BENCH_ENVS; do
        echo "== manyquad bench --envs $n"
        timeout "${BENCH_TIMEOUT:-180}" python3 -m manyquad.cli bench --device cuda:0 --envs "$n" --steps 200 --train \
          ${BENCH_CONFIG:+--config "$BENCH_CONFIG"} "${kernels[@]}" --json > "$OUT/bench_$n${BENCH_CONFIG:+_$BENCH_CONFIG}.json"
        cat "$OUT/bench_$n${BENCH_CONFIG:+_$BENCH_CONFIG}.json"; kernels=()
      done
      echo "== floor benchmarks (../shared/gpu, copied to train/gpu/floor)"
      floor_envs=$(echo "$BENCH_ENVS" | tr ' ' '\n' | sort -n | sed -n '1p;$p' | sort -un | tr '\n' ' ')
      for f in $FLOORS; do
        case $f in
          plain) timeout 120 python3 train/gpu/floor/bench_floor.py $floor_envs ;;
          hetero) timeout 120 python3 train/gpu/floor/bench_floor_hetero.py 4095 ;;
          prune) timeout 120 python3 train/gpu/floor/bench_floor_prune.py 4096 ;;
          ppo) timeout 120 python3 train/gpu/floor/bench_ppo_floor.py ;;
        esac
      done
      ;;
    train)
      TRAIN_SECONDS=$(( CALL_SECONDS - ($(date +%s) - started) - EVAL_SECONDS ))
      [ "$TRAIN_SECONDS" -gt 60 ] || { echo "== no time left to train ($TRAIN_SECONDS s)"; continue; }
      run=.gpu_run/$RUN
      train_started=$(date +%s)
      # A run that must span sessions is committed under train/gpu/resume/ (.gpu_run/ is ignored and goes with
      # the machine): a fresh machine resumes from there.
      committed=train/gpu/resume/$RUN/checkpoint_latest.json
      if [ ! -f "$run/checkpoint_latest.json" ]; then
        if [ -f "$committed" ]; then
          echo "== resuming from the committed train/gpu/resume/$RUN"
          mkdir -p .gpu_run && cp -r "train/gpu/resume/$RUN" "$run"
        elif git ls-files --error-unmatch "$committed" >/dev/null 2>&1; then
          # Tracked but not here: train/gpu/slim.sh left it out. Training fresh would silently redo the run.
          echo "== $committed is committed but not in this checkout (train/gpu/slim.sh on?): not training $RUN" >&2
          continue
        fi
      fi
      if [ -f "$run/checkpoint_latest.json" ]; then
        echo "== manyquad train --resume $run"
        manyquad train --resume "$run" --device cuda:0 --time-limit "$TRAIN_SECONDS"
      else
        echo "== manyquad train --config $CONFIG"
        mkdir -p .gpu_run
        manyquad train --config "train/configs/$CONFIG.toml" --device cuda:0 --run-dir "$run" ${SEED:+--seed "$SEED"} \
          ${MAX_ITERATIONS:+--max-iterations "$MAX_ITERATIONS"} ${INIT_FROM:+--init-from "$INIT_FROM"} \
          --time-limit "$TRAIN_SECONDS"
      fi
      echo "== train stage: $(( $(date +%s) - train_started )) s wall-clock (env set-up included)"
      # Back to this machine, as one file (8 come back a call): the run with only its latest checkpoint (what resumes).
      latest=$(python3 -c "import json;print(json.load(open('$run/checkpoint_latest.json'))['checkpoint'])") && \
        (cd .gpu_run && { find "$RUN" -type f ! -name 'model_*.pt'; echo "$RUN/$latest"; } \
          | tar czf "$OUT/run_$RUN.tar.gz" -T -)
      for it in $KEEP_ITERATIONS; do [ -f "$run/model_$it.pt" ] && cp "$run/model_$it.pt" "$OUT/${RUN}_model_$it.pt"; done
      ;;
    eval)
      ck=$(ls -t .gpu_run/$RUN/model_*.pt 2>/dev/null | head -1)
      [ -n "$ck" ] && manyquad play --checkpoint "$ck" --robots all --seconds 20 --device cuda:0 --json "$OUT/play_$RUN.json"
      ;;
  esac
done
