"""The compiled kernel's thread count, and PyTorch's, for a block of work that shares the
cores with worker processes (``formation evaluate``, ES training).

Each process that runs a batch of 32 formations or more takes the threaded kernel, whose
threads wait for each other at the end of every call. With several such processes on the
same cores those threads are descheduled in turn, and the others wait for them: on the 2-core
machine of docs/benchmarks.md one thread per process made ES training about 6% faster
(docs/training.md) and ``formation evaluate`` a median 0.35 s faster. The numbers do not
depend on the thread count (each formation is computed alone). PyTorch's intra-op threads
(a saved SB3 model's network, run by the main process of ``formation evaluate`` while the
workers run the baselines) are set with :func:`torch_threads`: its small products gain
nothing from a second thread on cores the workers use (the shipped PPO's actions are the same
bits on one thread and on two).
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator


def set_kernel_threads(count: int) -> int:
    """The kernel's threads in this process set to ``count``; the count before."""
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(count)
    return before


@contextlib.contextmanager
def kernel_threads(count: int | None) -> Iterator[None]:
    """The kernel's threads in this process set to ``count`` inside the block, restored after
    (None: unchanged, and numba's threading layer not started)."""
    if count is None:
        yield
        return
    before = set_kernel_threads(count)
    try:
        yield
    finally:
        set_kernel_threads(before)


@contextlib.contextmanager
def torch_threads(count: int | None) -> Iterator[None]:
    """PyTorch's intra-op threads set to ``count`` inside the block, restored after, when
    PyTorch is loaded (a saved model imports it; this does not); None: unchanged."""
    torch = sys.modules.get("torch")
    if count is None or torch is None:
        yield
        return
    before = torch.get_num_threads()
    torch.set_num_threads(count)
    try:
        yield
    finally:
        torch.set_num_threads(before)
