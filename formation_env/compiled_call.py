"""A numba function called on the hot path with arguments of fixed types, without re-typing
them on every call.

numba's dispatcher types every argument on every call. For plain arrays and numbers that is
fast (a C fingerprint), but for the named bundles the env's compiled step takes (a named tuple
of read-only arrays, structured-array records) it runs Python code: ~5 µs a call at batch 1, a
7% slower env step. :class:`FixedTypes` dispatches the first call normally (compiling or
loading the cache, checking every type), then calls the chosen machine code's entry point
directly (~3 µs).

The contract: every later call passes arguments of the SAME numba types as the first (same
dtypes, dimensions, layouts, read-only flags, tuple structure). The env builds every argument
itself (fresh buffers from one allocator, the simulator's own bundle), so this holds by
construction; calling it with other types is undefined — use the dispatcher for that.

Its first call also takes a lock that other processes share (:func:`compile_lock`), so that
worker processes started together compile such a function once: the first compiles and
writes numba's cache, the others wait and then load it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any


@contextlib.contextmanager
def compile_lock(dispatcher: Any) -> Iterator[None]:
    """An exclusive lock (``fcntl.flock``) on ``__pycache__/<name>.compile.lock`` beside the
    function's source file, held while this process compiles (or loads) ``dispatcher`` for the
    first time; no lock where there is no ``fcntl``, no source file, no writable folder or no
    flock on its file system."""
    handle = _lock_file(dispatcher)
    if handle is None:
        yield
        return
    with handle:
        try:
            import fcntl

            fcntl.flock(handle, fcntl.LOCK_EX)
        except OSError:  # a file system without flock (some NFS, Lustre): compile unlocked
            handle = None
        try:
            yield
        finally:
            if handle is not None:
                fcntl.flock(handle, fcntl.LOCK_UN)


def _lock_file(dispatcher: Any) -> Any:
    """The open lock file for ``dispatcher``'s first call, or None (see :func:`compile_lock`)."""
    try:
        import fcntl  # noqa: F401 (POSIX only)
    except ImportError:
        return None
    if getattr(dispatcher, "overloads", None):  # compiled here already: nothing to wait for
        return None
    function = getattr(dispatcher, "py_func", None)
    source = Path(getattr(getattr(function, "__code__", None), "co_filename", "") or "")
    if not source.is_file():  # <stdin>, exec'd code: no folder of its own
        return None
    try:
        folder = source.parent / "__pycache__"
        folder.mkdir(exist_ok=True)
        return open(folder / f"{function.__qualname__}.compile.lock", "w")  # noqa: SIM115
    except OSError:  # a read-only install: no lock
        return None


class FixedTypes:
    """``FixedTypes(dispatcher)(*args)``: the dispatcher's result, after the first call without
    re-typing the arguments (see the module docstring)."""

    def __init__(self, dispatcher: Any) -> None:
        self.dispatcher = dispatcher
        self._entry: Any = None

    def __call__(self, *args: Any) -> Any:
        if self._entry is not None:
            return self._entry(*args)
        with compile_lock(self.dispatcher):
            result = self.dispatcher(*args)
        signature = tuple(self.dispatcher.typeof_pyval(a) for a in args)
        self._entry = self.dispatcher.overloads[signature].entry_point
        return result
