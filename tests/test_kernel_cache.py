"""The guard against stale numba caches (``redgraf_env.kernel_cache``)."""

from pathlib import Path

from redgraf_env.kernel_cache import STAMP, drop_stale_kernels


def test_cached_kernels_are_dropped_when_any_kernel_source_changes(tmp_path: Path):
    pkg, other = tmp_path / "pkg", tmp_path / "agents"
    for folder in (pkg, other):
        (folder / "__pycache__").mkdir(parents=True)
    (pkg / "filters.py").write_text("@njit(cache=True)\ndef order_stats(): ...\n")
    (pkg / "tasks.py").write_text("TASKS = {}\n")  # no kernels: not watched
    (other / "attacks.py").write_text("@njit(cache=True)\ndef stealth(): ...\n")

    def cache() -> list[Path]:
        files = [pkg / "__pycache__" / "fused._step-1.py311.nbi", other / "__pycache__" / "attacks.a-3.py311.1.nbc"]
        for f in files:
            f.write_bytes(b"compiled")
        return files

    files = cache()
    assert drop_stale_kernels([pkg, other])  # no digest yet: dropped, digest recorded
    assert not any(f.exists() for f in files) and (pkg / "__pycache__" / STAMP).exists()
    files = cache()
    assert not drop_stale_kernels([pkg, other]) and all(f.exists() for f in files)  # unchanged: kept
    (pkg / "tasks.py").write_text("TASKS = {'a': 1}\n")
    assert not drop_stale_kernels([pkg, other]) and all(f.exists() for f in files)
    (other / "attacks.py").write_text("@njit(cache=True)\ndef stealth(): return 1\n")  # a callee in another folder
    assert drop_stale_kernels([pkg, other]) and not any(f.exists() for f in files)
    assert not drop_stale_kernels([pkg, other])


def test_a_folder_it_cannot_write_to_is_left_alone(tmp_path: Path):
    assert not drop_stale_kernels([tmp_path / "missing"])
