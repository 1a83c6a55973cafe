"""numba's disk cache must never run stale machine code.

numba keys a cached function by its OWN source file (its modification time and size). It does
not notice an edit to what the function compiled in from other files: functions it inlines
(the plants' right-hand sides, the traction law), constants it reads (the observation indices
of ``observation_spec.py``, the plant codes) or compiled callees linked into it. After such an
edit — or a ``git pull`` into an editable install — the old machine code would silently run.

The guard: one fingerprint of every source file of the packages that hold compiled code
(``formation_env`` and ``baselines``), kept beside the cache as ``formation_env.nbstamp``.
When the fingerprint changes, every numba cache file of those packages is deleted BEFORE any
compiled function loads, so everything recompiles once from the current sources. It runs when
``formation_env`` is imported (before its submodules); a cache folder that cannot be written
is left as it is. Corrupted entries and read-only locations: :mod:`formation_env.cache_heal`.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

STAMP = "formation_env.nbstamp"
CACHE_SUFFIXES = (".nbi", ".nbc")


def fingerprint(roots: Iterable[Path]) -> str:
    """A hash of the relative path and content of every ``*.py`` under ``roots``."""
    digest = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            digest.update(str(path.relative_to(root.parent)).encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def shared_cache_folders() -> list[Path]:
    """numba's cache folders outside the source tree: ``NUMBA_CACHE_DIR`` when set, and the
    user-wide folder it falls back to when the package's ``__pycache__`` is not writable."""
    from numba.misc.appdirs import AppDirs

    user = os.environ.get("NUMBA_CACHE_DIR")
    wide = AppDirs(appname="numba", appauthor=False).user_cache_dir
    return [Path(p) for p in (user, wide) if p]


def cache_folders(roots: Iterable[Path], only_numba_cache_dir: bool = False) -> list[Path]:
    """Where numba keeps the cache of these packages: ``__pycache__`` beside the sources, and
    the folder numba derives for each source folder (its name and a hash of its absolute
    path) under :func:`shared_cache_folders` — nothing else there is touched. With
    ``only_numba_cache_dir``, only those under NUMBA_CACHE_DIR (where numba caches when that
    folder is usable: it then reads and writes nowhere else)."""
    from numba.core.caching import _CacheLocator

    roots = list(roots)
    folders = [] if only_numba_cache_dir else [p for r in roots for p in r.rglob("__pycache__")]
    sources = sorted({p.parent.resolve() for root in roots for p in root.rglob("*.py")})
    shared = shared_cache_folders()
    for base in shared[:1] if only_numba_cache_dir else shared:
        for source in sources:
            folder = base / _CacheLocator.get_suitable_cache_subpath(str(source / "any.py"))
            if folder.is_dir():
                folders.append(folder)
    return folders


def guard(roots: Iterable[Path], stamp_folder: Path) -> bool:
    """Delete the numba cache of ``roots`` if their sources changed since the stamp in
    ``stamp_folder`` was written; returns True when it cleared the cache."""
    roots = [Path(r) for r in roots]
    stamp = Path(stamp_folder) / STAMP
    current = fingerprint(roots)
    try:
        if stamp.read_text() == current:
            return False
    except OSError:
        pass  # no stamp yet: a fresh install, or a cache from before the guard
    # A stamp under a usable NUMBA_CACHE_DIR covers only the cache there: the cache beside the
    # sources keeps its own stamp (a run with a fresh NUMBA_CACHE_DIR leaves it as it is). An
    # unusable NUMBA_CACHE_DIR (numba then falls back to the other locations, and so does the
    # stamp) clears them all.
    cleared = False
    for folder in cache_folders(roots, _in_numba_cache_dir(stamp_folder)):
        for path in folder.glob("*"):
            if path.suffix in CACHE_SUFFIXES:
                try:
                    path.unlink()
                    cleared = True
                except OSError:
                    pass  # read-only: numba will not write there either
    try:
        stamp.parent.mkdir(parents=True, exist_ok=True)
        stamp.write_text(current)
    except OSError:
        pass
    return cleared


def _in_numba_cache_dir(stamp_folder: Path | None) -> bool:
    """Whether ``stamp_folder`` is one of the folders numba derives directly under
    NUMBA_CACHE_DIR (numba then caches there and nowhere else); a stamp elsewhere, even in a
    folder below NUMBA_CACHE_DIR (a checkout inside it), covers the other locations."""
    user = os.environ.get("NUMBA_CACHE_DIR")
    if not user or stamp_folder is None:
        return False
    return Path(stamp_folder).resolve().parent == Path(user).resolve()


def packages() -> list[Path]:
    """The source folders of the packages with compiled code (those that are importable)."""
    here = Path(__file__).resolve().parent
    roots = [here]
    sibling = here.parent / "baselines"
    if sibling.is_dir():
        roots.append(sibling)
    return roots


def run() -> bool:
    """The guard for the installed packages (called by ``formation_env/__init__.py``), and
    :func:`formation_env.cache_heal.install` for them (corrupted entries recompile, no
    writable cache location runs uncached)."""
    from formation_env import cache_heal

    roots = packages()
    cache_heal.install(roots)
    folder = stamp_folder(roots[0])
    return folder is not None and guard(roots, folder)


def _writable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".probe-{os.getpid()}"
        probe.write_bytes(b"")
        probe.unlink()
        return True
    except OSError:
        return False


def stamp_folder(root: Path) -> Path | None:
    """Where the stamp lives: beside the cache numba will use for ``root`` — its
    ``__pycache__``, or its folder under :func:`shared_cache_folders` when that is read-only
    (a read-only install); None when nothing is writable (numba then runs uncached)."""
    from numba.core.caching import _CacheLocator

    subpath = _CacheLocator.get_suitable_cache_subpath(str(root.resolve() / "any.py"))
    user = os.environ.get("NUMBA_CACHE_DIR")
    candidates = [Path(user) / subpath] if user else []
    candidates.append(root / "__pycache__")
    candidates += [base / subpath for base in shared_cache_folders()[1 if user else 0 :]]
    return next((c for c in candidates if _writable(c)), None)


def is_warm() -> bool:
    """Whether the compiled cache of the installed package holds entries (False on a fresh
    install or after a source change: the next run compiles first — commands say so)."""
    roots = packages()
    only_user = _in_numba_cache_dir(stamp_folder(roots[0]))
    return any(
        path.suffix == ".nbi"
        for folder in cache_folders(roots, only_user)
        for path in folder.glob("*")
    )
