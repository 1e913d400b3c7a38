#!/usr/bin/env bash
# On the GPU machine: unpack the CUDA binaries compiled ahead of time on the CPU machine
# (`python -m manyquad.training.cuda_cache CONFIG... -o .gpu/cuda_cache.tar.xz`, carried into the call) into Warp's
# kernel cache, once per machine, so that a fresh machine loads them instead of compiling them. run.sh calls it;
# without the archive it does nothing. Runs beside each other (queues.sh's test stage) take turns on a lock.
set -uo pipefail
archive=${1:-.gpu/cuda_cache.tar.xz}
[ -f "$archive" ] || exit 0
cache=$(python3 -c "import warp, warp._src.build as build; build.init_kernel_cache(); print(warp.config.kernel_cache_dir)") \
  || { echo "== CUDA cache: no Warp kernel cache found; $archive not unpacked" >&2; exit 0; }
stamp="$cache/.manyquad_cuda_cache_$(sha256sum "$archive" | cut -c1-16)"
(
  flock 9
  [ -f "$stamp" ] && exit 0
  if tar -xJf "$archive" -C "$cache"; then
    touch "$stamp"
    echo "== CUDA cache: $(tar -tJf "$archive" | grep -c 'cubin$') binaries from $archive unpacked into $cache"
  else
    echo "== CUDA cache: $archive could not be unpacked; the kernels compile as before" >&2
  fi
) 9>/tmp/manyquad_cuda_cache.lock
