"""The compiled cache cannot go stale: any source change clears it before anything loads."""

import os
import subprocess
import sys

import pytest

from formation_env import cache_guard

_DEVELOPERS = os.environ.get("NUMBA_CACHE_DIR")
"""A developer's own NUMBA_CACHE_DIR: where numba caches in this process (fixed at import)."""


@pytest.fixture(autouse=True)
def _no_numba_cache_dir(monkeypatch):
    """The tests set NUMBA_CACHE_DIR themselves where they need it (a developer's own would
    change where the guard looks); those about the installed package keep the developer's."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)


def _installed_cache_dir(monkeypatch):
    if _DEVELOPERS is not None:
        monkeypatch.setitem(os.environ, "NUMBA_CACHE_DIR", _DEVELOPERS)


def _package(tmp_path, name="pkg"):
    root = tmp_path / "src" / name
    (root / "sub" / "__pycache__").mkdir(parents=True)
    (root / "__pycache__").mkdir()
    (root / "a.py").write_text("X = 1\n")
    (root / "sub" / "b.py").write_text("Y = 2\n")
    return root


def _cache_files(root):
    names = ("m.f-1.py311.nbi", "m.f-1.py311.1.nbc", "sub.g-3.py311.nbi")
    files = [root / "__pycache__" / names[0], root / "__pycache__" / names[1],
             root / "sub" / "__pycache__" / names[2]]  # fmt: skip
    for path in files:
        path.write_bytes(b"machine code")
    bytecode = root / "__pycache__" / "a.cpython-311.pyc"  # not numba's: never touched
    bytecode.write_bytes(b"pyc")
    return files, bytecode


def test_a_source_change_clears_every_cache_file_once(tmp_path):
    root = _package(tmp_path)
    files, bytecode = _cache_files(root)
    stamp = root / "__pycache__"
    assert cache_guard.guard([root], stamp)  # no stamp yet: a cache of unknown sources
    assert not any(p.exists() for p in files) and bytecode.exists()
    files, _ = _cache_files(root)
    assert not cache_guard.guard([root], stamp)  # same sources: the cache stays
    assert all(p.exists() for p in files)
    (root / "sub" / "b.py").write_text("Y = 3\n")  # an edit in ANY file of the package
    assert cache_guard.guard([root], stamp)
    assert not any(p.exists() for p in files)


def test_numba_cache_dir_entries_are_cleared_and_nothing_else(tmp_path, monkeypatch):
    """Under NUMBA_CACHE_DIR numba files each source folder's cache under a folder of its own
    (made here by numba itself, in a fresh process); only those of the guarded package go."""
    root = _package(tmp_path)
    (root / "sub" / "m.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n"
    )
    user = tmp_path / "numba_cache"
    program = f"import sys; sys.path.insert(0, {str(root.parent)!r}); import pkg.sub.m as m; m.f(1)"
    subprocess.run([sys.executable, "-c", program], check=True,
                   env={**os.environ, "NUMBA_CACHE_DIR": str(user)})  # fmt: skip
    ours = list(user.rglob("*.nbi"))
    assert ours, "numba wrote no cache under NUMBA_CACHE_DIR"
    other = user / "someone_else"
    other.mkdir()
    (other / "z.f-1.py311.nbi").write_bytes(b"x")
    monkeypatch.setitem(os.environ, "NUMBA_CACHE_DIR", str(user))
    assert cache_guard.guard([root], root / "__pycache__")
    assert not any(p.exists() for p in ours)
    assert (other / "z.f-1.py311.nbi").exists()


def test_a_fresh_numba_cache_dir_leaves_the_cache_beside_the_sources(tmp_path, monkeypatch):
    """A process under NUMBA_CACHE_DIR caches only there: its guard clears only there, and the
    cache beside the sources stays valid under its own stamp (benchmarks/core.py times a first
    compile this way; it had wiped the user's warm cache)."""
    root = _package(tmp_path)
    files, _ = _cache_files(root)
    assert cache_guard.guard([root], root / "__pycache__")  # no stamp yet: cleared once
    files, _ = _cache_files(root)
    assert not cache_guard.guard([root], root / "__pycache__")
    monkeypatch.setitem(os.environ, "NUMBA_CACHE_DIR", str(tmp_path / "fresh"))
    assert not cache_guard.guard([root], tmp_path / "fresh" / "pkg")  # nothing to clear there
    assert all(p.exists() for p in files)
    monkeypatch.delitem(os.environ, "NUMBA_CACHE_DIR")
    assert not cache_guard.guard([root], root / "__pycache__")
    assert all(p.exists() for p in files)


def test_an_unusable_numba_cache_dir_clears_where_numba_falls_back_to(tmp_path, monkeypatch):
    """NUMBA_CACHE_DIR inside a regular file: numba caches beside the sources instead, the
    stamp goes there, and a source change clears the cache there."""
    root = _package(tmp_path)
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setitem(os.environ, "NUMBA_CACHE_DIR", str(blocker / "cache"))
    folder = cache_guard.stamp_folder(root)
    assert folder == root / "__pycache__"
    cache_guard.guard([root], folder)
    files, _ = _cache_files(root)
    assert not cache_guard.guard([root], folder)
    (root / "a.py").write_text("X = 2\n")
    assert cache_guard.guard([root], folder)
    assert not any(p.exists() for p in files)


def test_a_checkout_inside_numba_cache_dir_is_still_cleared_beside_its_sources(
    tmp_path, monkeypatch
):
    """A stamp beside the sources (numba could not use NUMBA_CACHE_DIR) covers the cache
    there, even when the checkout lies below NUMBA_CACHE_DIR."""
    root = _package(tmp_path)
    monkeypatch.setitem(os.environ, "NUMBA_CACHE_DIR", str(tmp_path))
    cache_guard.guard([root], root / "__pycache__")
    files, _ = _cache_files(root)
    (root / "a.py").write_text("X = 5\n")
    assert cache_guard.guard([root], root / "__pycache__")
    assert not any(p.exists() for p in files)


def test_a_read_only_package_keeps_its_stamp_in_the_shared_cache(tmp_path, monkeypatch):
    root = _package(tmp_path)
    (root / "__pycache__").rmdir()
    (root / "__pycache__").write_text("not a folder: the package is read-only here")
    monkeypatch.setitem(os.environ, "NUMBA_CACHE_DIR", str(tmp_path / "shared"))
    folder = cache_guard.stamp_folder(root)
    assert folder is not None and folder.is_relative_to(tmp_path / "shared")
    monkeypatch.delitem(os.environ, "NUMBA_CACHE_DIR")
    monkeypatch.setitem(os.environ, "XDG_CACHE_HOME", str(tmp_path / "xdg"))
    folder = cache_guard.stamp_folder(root)
    assert folder is not None and folder.is_relative_to(tmp_path / "xdg")


def test_the_installed_packages_are_guarded(monkeypatch):
    _installed_cache_dir(monkeypatch)
    roots = cache_guard.packages()
    assert [r.name for r in roots][:1] == ["formation_env"]
    stamp = cache_guard.stamp_folder(roots[0]) / cache_guard.STAMP
    assert stamp.read_text() == cache_guard.fingerprint(roots)


def test_is_warm_says_whether_anything_compiled_is_cached(tmp_path, monkeypatch):
    from formation_env import parallel_env

    _installed_cache_dir(monkeypatch)
    parallel_env("paper_b_mu07").reset(seed=0)  # compiles (or loads) and caches the kernels
    assert cache_guard.is_warm()
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)  # the package below: cached in-tree
    root = _package(tmp_path)
    monkeypatch.setattr(cache_guard, "packages", lambda: [root])
    assert not cache_guard.is_warm()
    (root / "__pycache__" / "m.f-1.py311.nbi").write_bytes(b"x")
    assert cache_guard.is_warm()
