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
is left as it is (numba then compiles in memory where it cannot cache).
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


def cache_folders(roots: Iterable[Path]) -> list[Path]:
    """Where numba keeps the cache of these packages: ``__pycache__`` beside the sources, or
    the matching folders under ``NUMBA_CACHE_DIR`` when that is set."""
    roots = list(roots)
    folders = [p for root in roots for p in root.rglob("__pycache__")]
    user = os.environ.get("NUMBA_CACHE_DIR")
    if user:  # numba mirrors each source folder's absolute path there; nothing else is touched
        for root in roots:
            mirror = Path(user) / root.resolve().relative_to(root.resolve().anchor)
            if mirror.is_dir():
                folders += [mirror, *(p for p in mirror.rglob("*") if p.is_dir())]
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
    cleared = False
    for folder in cache_folders(roots):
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


def packages() -> list[Path]:
    """The source folders of the packages with compiled code (those that are importable)."""
    here = Path(__file__).resolve().parent
    roots = [here]
    sibling = here.parent / "baselines"
    if sibling.is_dir():
        roots.append(sibling)
    return roots


def run() -> bool:
    """The guard for the installed packages (called by ``formation_env/__init__.py``)."""
    roots = packages()
    return guard(roots, roots[0] / "__pycache__")
