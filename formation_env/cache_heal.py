"""A compiled cache that heals: a corrupted entry is discarded and recompiled, and where no
cache location is writable the package runs uncached — each with a warning, never a crash.

numba reads its on-disk cache with ``pickle`` and lets every error but ``OSError`` escape, so
one truncated or emptied ``.nbi``/``.nbc`` file (what a killed process or a full disk leaves)
made every later run fail with ``UnpicklingError``/``EOFError`` until a user deleted files by
hand; and with a read-only install and a read-only home, ``njit(cache=True)`` raised
``RuntimeError: cannot cache function … no locator available`` at import. :func:`install`
wraps the two numba entry points involved — loading a cached overload and enabling a
function's cache — for the functions whose source lies under the given package folders
only; every other numba user in the process keeps numba's own behaviour.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

_ROOTS: list[Path] = []
_UNCACHED_WARNED: list[bool] = [False]


def _ours(py_func: Any) -> bool:
    import inspect

    try:
        source = Path(inspect.getfile(py_func)).resolve()
    except (TypeError, OSError):
        return False
    return any(source.is_relative_to(root) for root in _ROOTS)


def discard(cache: Any) -> list[Path]:
    """Delete one function's cache files (its index and every data file it numbers)."""
    index = Path(cache._cache_file._index_path)
    stem = index.name[: -len(".nbi")]
    removed = []
    for path in [index, *index.parent.glob(f"{stem}.*.nbc")]:
        try:
            path.unlink()
            removed.append(path)
        except OSError:
            pass
    return removed


def install(roots: Iterable[Path]) -> None:
    """Heal the numba cache of the functions defined under ``roots`` (idempotent: later calls
    add roots)."""
    from numba.core import caching, dispatcher

    for root in roots:
        root = Path(root).resolve()
        if root not in _ROOTS:
            _ROOTS.append(root)
    if getattr(caching.Cache.load_overload, "_formation_env_heals", False):
        return
    load_overload = caching.Cache.load_overload
    enable_caching = dispatcher.Dispatcher.enable_caching

    def load_or_discard(self: Any, sig: Any, target_context: Any) -> Any:
        try:
            return load_overload(self, sig, target_context)
        except Exception as error:  # noqa: BLE001 (any unreadable entry: recompile)
            if not _ours(self._py_func):
                raise
            removed = discard(self)
            warnings.warn(
                f"formation_env: the compiled cache of {self._py_func.__qualname__} could not "
                f"be read ({type(error).__name__}: {error}); discarded {len(removed)} file(s) "
                f"in {Path(self._cache_path)} and recompiling (the new code is cached again)",
                RuntimeWarning,
                stacklevel=2,
            )
            return None

    def enable_or_run_uncached(self: Any) -> None:
        try:
            enable_caching(self)
        except RuntimeError as error:
            if "no locator available" not in str(error) or not _ours(self.py_func):
                raise
            self._cache = caching.NullCache()
            if not _UNCACHED_WARNED[0]:
                _UNCACHED_WARNED[0] = True
                warnings.warn(
                    "formation_env: no writable location for numba's compiled cache (the "
                    "package folder, NUMBA_CACHE_DIR and the user cache folder are all "
                    "read-only); running uncached — every process compiles its kernels "
                    "again. Set NUMBA_CACHE_DIR to a writable folder to cache them.",
                    RuntimeWarning,
                    stacklevel=2,
                )

    load_or_discard._formation_env_heals = True  # type: ignore[attr-defined]
    caching.Cache.load_overload = load_or_discard
    dispatcher.Dispatcher.enable_caching = enable_or_run_uncached
