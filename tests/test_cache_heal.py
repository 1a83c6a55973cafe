"""A compiled cache that heals: corrupted entries recompile with a warning; no writable cache
location runs uncached with a warning. A tiny package of our own is compiled in fresh processes
(the mechanism is the one ``formation_env`` installs for itself)."""

import os
import subprocess
import sys

import pytest

from formation_env import cache_heal

PROGRAM = """
import sys, warnings
warnings.simplefilter("always")
sys.path.insert(0, {root!r})
from formation_env import cache_heal
cache_heal.install([{package!r}])
import pkg.mod
print("RESULT", pkg.mod.f(41))
"""


def _package(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "mod.py").write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef f(x):\n    return x + 1\n"
    )
    return package


def _run(tmp_path, package, **env):
    program = PROGRAM.format(root=str(tmp_path), package=str(package))
    environment = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    environment.update(env)
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True,
                          env=environment, timeout=120)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "RESULT 42" in done.stdout
    return done.stderr


def _corrupt(path, how):
    data = path.read_bytes()
    path.write_bytes({"empty": b"", "truncate": data[: len(data) // 2],
                      "garbage": data[:8] + b"\x00" * (len(data) - 8)}[how])  # fmt: skip


@pytest.mark.parametrize(
    "suffix, how", [(".nbi", "empty"), (".nbi", "truncate"), (".nbc", "empty"),
                    (".nbc", "truncate"), (".nbc", "garbage")],
)  # fmt: skip
def test_a_corrupted_cache_file_is_discarded_recompiled_and_cached_again(tmp_path, suffix, how):
    package = _package(tmp_path)
    assert "could not be read" not in _run(tmp_path, package)
    (entry,) = (package / "__pycache__").glob(f"*{suffix}")
    _corrupt(entry, how)
    warned = _run(tmp_path, package)
    assert "compiled cache of f could not be read" in warned and "recompiling" in warned
    assert entry.exists() and entry.stat().st_size > 8  # written again, whole
    assert "could not be read" not in _run(tmp_path, package)  # and it loads now


def test_no_writable_cache_location_runs_uncached_with_a_warning(tmp_path):
    package = _package(tmp_path)
    (package / "__pycache__").write_text("a file where numba wants its folder")
    blocked = tmp_path / "not_a_folder"
    blocked.write_text("")
    warned = _run(tmp_path, package, XDG_CACHE_HOME=str(blocked / "cache"),
                  HOME=str(blocked / "home"))  # fmt: skip
    assert "running uncached" in warned and "NUMBA_CACHE_DIR" in warned


def test_other_numba_users_keep_numbas_behaviour(tmp_path):
    """The net covers the packages it was given: a corrupt entry of someone else's function
    still raises as numba does."""
    package = _package(tmp_path)
    program = PROGRAM.format(root=str(tmp_path), package=str(tmp_path / "elsewhere"))
    subprocess.run([sys.executable, "-c", program], check=True, capture_output=True)
    (entry,) = (package / "__pycache__").glob("*.nbi")
    _corrupt(entry, "empty")
    done = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True)
    assert done.returncode != 0 and "EOFError" in done.stderr


def test_formation_env_heals_its_own_cache():
    from numba.core import caching

    import formation_env  # noqa: F401 (importing it installs the net)

    assert getattr(caching.Cache.load_overload, "_formation_env_heals", False)
    assert any(root.name == "formation_env" for root in cache_heal._ROOTS)
