"""Compile, on a machine without a GPU, the CUDA kernels a GPU run will load, and pack them for Warp's kernel cache.

A fresh GPU machine compiles every Warp module it loads (NVRTC), and this project's GPU machines start bare each
time: on an H200 the installing call spent 165 s building the env and 86 s in its first training
iteration, where a warm machine, its cache full, needs about 60 s for both. Warp names a module's CUDA binary by a hash
of its code and options, the same on every machine, so the binaries can be built here, ahead of time
(``warp.compile_aot_module``, NVRTC from Warp's wheel), and unpacked into the GPU machine's kernel cache, where
``Module.load`` finds them and skips the compile (``train/gpu/unpack_cuda_cache.sh``).

Which modules: those the configs' envs load when built and stepped on the CPU, one env per robot. Modules whose code
depends on the env count (the broad phase's, sized by the worlds) or that CUDA launches with another block size
(mujoco_warp's tiled solver kernels) get other hashes there and are still compiled on the GPU; the rest load.

    python -m manyquad.training.cuda_cache velocity forward_fast -o .gpu/cuda_cache.tar.xz
    python -m manyquad.training.cuda_cache velocity --check .gpu/cuda_cache.tar.xz --device cuda:0

``--check`` (on the GPU machine, after ``train/gpu/unpack_cuda_cache.sh``) builds and steps the configs' envs there
and says which of the modules they loaded the archive held, and how long that took.
"""

from __future__ import annotations

import argparse
import dataclasses
import tarfile
import time
from collections.abc import Iterable
from pathlib import Path

import torch
import warp as wp

DEFAULT_ARCH = 90
"""sm_90: the H100 and the H200."""


def load_modules_of(config_names: Iterable[str], steps: int = 3, device: str = "cpu", envs_per_robot: int = 1) -> None:
    """Build each config's env on ``device`` (``envs_per_robot`` each) and step it, so that Warp loads its modules."""
    from manyquad.policy.config import load_config, resolve_config_path
    from manyquad.policy.env_factory import resolve_env_factory

    for name in config_names:
        cfg = load_config(resolve_config_path(name))
        env_cfg = dataclasses.replace(cfg.env, robots=dict.fromkeys(cfg.env.robots, envs_per_robot), device=device)
        env = resolve_env_factory(None)(env_cfg)
        env.get_observations()
        actions = torch.zeros(env.num_envs, env.num_actions, device=env.device)
        for _ in range(steps):
            env.step(actions)


def loaded_modules() -> list[wp.Module]:
    """Every Warp module loaded on some device in this process."""
    from warp._src.context import user_modules

    return [module for module in user_modules.values() if module.execs]


def cuda_cache_files(modules: Iterable[wp.Module], arch: int = DEFAULT_ARCH) -> list[Path]:
    """Compile ``modules`` for sm_``arch`` (CUBIN) into this machine's kernel cache; each binary and its metadata,
    the two files ``Module.load`` looks for before it compiles."""
    files = []
    for module in modules:
        (binary,) = wp.compile_aot_module(module, arch=arch, use_ptx=False)
        binary = Path(binary)
        meta = binary.parent / f"{binary.parent.name}.meta"
        if not binary.is_file() or not meta.is_file():
            raise FileNotFoundError(f"compile_aot_module({module.name!r}) left no {binary.name} and {meta.name}")
        files += [binary, meta]
    return files


def archived(modules: Iterable[wp.Module], archive: str | Path, device: str) -> tuple[list[str], list[str]]:
    """The identifiers of the modules loaded on ``device`` whose binary ``archive`` holds, and of those it does not."""
    with tarfile.open(archive) as tar:
        held = {Path(name).parts[0] for name in tar.getnames()}
    context = wp.get_device(device).context
    loaded = sorted(
        {
            module.get_module_identifier(block_dim)
            for module in modules
            for ctx, block_dim in module.execs
            if ctx == context
        }
    )
    return [m for m in loaded if m in held], [m for m in loaded if m not in held]


def pack(files: Iterable[Path], cache_dir: str | Path, output: str | Path) -> int:
    """``files`` (under ``cache_dir``) into the xz tarball ``output``, by their paths in the cache; its size [bytes]."""
    cache_dir, output = Path(cache_dir), Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    with tarfile.open(output, mode="w:xz") as tar:
        for path in files:
            tar.add(path, arcname=str(Path(path).relative_to(cache_dir)))
    return output.stat().st_size


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m manyquad.training.cuda_cache", description=__doc__.split("\n")[0])
    parser.add_argument("configs", nargs="+", help="the configs the GPU run trains (names in train/configs or paths)")
    parser.add_argument("-o", "--output", default=".gpu/cuda_cache.tar.xz", help="the tarball to write")
    parser.add_argument("--arch", type=int, default=DEFAULT_ARCH, help="the GPU's compute capability, e.g. 90")
    parser.add_argument("--check", metavar="ARCHIVE", help="say which modules ARCHIVE held, built on --device")
    parser.add_argument("--device", default="cuda:0", help="--check's device")
    parser.add_argument("--envs-per-robot", type=int, default=64, help="--check's env count per robot")
    args = parser.parse_args(argv)
    if args.check:
        started = time.perf_counter()
        load_modules_of(args.configs, device=args.device, envs_per_robot=args.envs_per_robot)
        seconds = time.perf_counter() - started
        held, missing = archived(loaded_modules(), args.check, args.device)
        total = len(held) + len(missing)
        print(f"cuda_cache: {len(held)} of {total} modules loaded on {args.device} were in {args.check}")
        print(f"cuda_cache: built and stepped in {seconds:.0f} s; compiled there: {', '.join(missing) or 'none'}")
        return

    started = time.perf_counter()
    load_modules_of(args.configs)
    modules = loaded_modules()
    seconds = time.perf_counter() - started
    print(f"cuda_cache: {len(modules)} modules loaded by {', '.join(args.configs)} ({seconds:.0f} s)")
    compile_started = time.perf_counter()
    files = cuda_cache_files(modules, args.arch)
    print(f"cuda_cache: compiled for sm_{args.arch} in {time.perf_counter() - compile_started:.0f} s")
    size = pack(files, str(wp.config.kernel_cache_dir), args.output)  # set by wp.init (the envs built above)
    print(f"cuda_cache: wrote {args.output}: {len(files) // 2} binaries, {size / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
