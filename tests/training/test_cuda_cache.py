"""The CUDA binaries compiled ahead of time on a CPU machine are the files a GPU machine's Warp looks for."""

import tarfile

import numpy as np
import pytest
import warp as wp
import warp._src.context as warp_context

from manyquad.training import cuda_cache

ARCH = cuda_cache.DEFAULT_ARCH


@wp.kernel
def _scale(x: wp.array(dtype=wp.float32), factor: float):
    i = wp.tid()
    x[i] = x[i] * factor


def _module() -> wp.Module:
    return _scale.module


@pytest.fixture
def nvrtc():
    wp.init()
    if ARCH not in (warp_context.runtime.nvrtc_supported_archs or ()):
        pytest.skip(f"this Warp has no NVRTC for sm_{ARCH}")


def test_a_loaded_module_is_listed():
    x = wp.array(np.ones(4, dtype=np.float32), device="cpu")
    wp.launch(_scale, dim=4, inputs=[x, 2.0], device="cpu")
    assert _module() in cuda_cache.loaded_modules()
    np.testing.assert_array_equal(x.numpy(), 2.0)


def test_the_packed_binary_is_found_in_a_fresh_cache_instead_of_compiled(nvrtc, tmp_path, monkeypatch):
    module = _module()
    files = cuda_cache.cuda_cache_files([module], ARCH)
    identifier = module.get_module_identifier(module.options["block_dim"])  # as Module.load names it on a GPU
    assert sorted(f.name for f in files) == [f"{identifier}.meta", f"{identifier}.sm{ARCH}.cubin"]
    archive = tmp_path / "cuda_cache.tar.xz"
    assert cuda_cache.pack(files, wp.config.kernel_cache_dir, archive) == archive.stat().st_size > 0
    with tarfile.open(archive) as tar:
        assert sorted(tar.getnames()) == sorted(f"{identifier}/{f.name}" for f in files)

    fresh = tmp_path / "fresh_cache"
    fresh.mkdir()
    monkeypatch.setattr(wp.config, "kernel_cache_dir", str(fresh))  # where Module.load looks; restored after
    assert module._compile(None, output_arch=ARCH, use_ptx=False) is True  # an empty cache compiles
    for path in fresh.rglob("*"):
        if path.is_file():
            path.unlink()
    with tarfile.open(archive) as tar:
        tar.extractall(fresh, filter="data")
    assert module._compile(None, output_arch=ARCH, use_ptx=False) is False  # the unpacked one is used


def test_check_tells_the_modules_the_archive_held_from_those_it_did_not(nvrtc, tmp_path):
    # On the CPU a module runs with block size 1, so its identifier there is not the CUDA one the archive holds.
    module = _module()
    x = wp.array(np.ones(2, dtype=np.float32), device="cpu")
    wp.launch(_scale, dim=2, inputs=[x, 3.0], device="cpu")
    archive = tmp_path / "cuda_cache.tar.xz"
    cuda_cache.pack(cuda_cache.cuda_cache_files([module], ARCH), wp.config.kernel_cache_dir, archive)
    held, missing = cuda_cache.archived([module], archive, "cpu")
    assert held == [] and missing == [module.get_module_identifier(1)]
    assert module.get_module_identifier(1) != module.get_module_identifier(module.options["block_dim"])
