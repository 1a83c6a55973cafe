"""The lock a compiled function's first call takes (formation_env/compiled_call.py): processes
started together compile it once; where locking is impossible the call still runs."""

import errno
import fcntl
import multiprocessing
import time

import numpy as np
from numba import njit

from formation_env import compiled_call
from formation_env.compiled_call import FixedTypes, compile_lock


@njit
def _double(x):
    return 2.0 * x


def _hold(seconds: float, ready) -> None:
    with compile_lock(_double):  # what a worker's first compile holds
        ready.set()
        time.sleep(seconds)


def test_a_second_process_waits_for_the_first_compile():
    ready = multiprocessing.get_context("spawn").Event()
    holder = multiprocessing.get_context("spawn").Process(target=_hold, args=(1.0, ready))
    holder.start()
    assert ready.wait(30)
    start = time.perf_counter()
    with compile_lock(_double):
        waited = time.perf_counter() - start
    holder.join(30)
    assert waited > 0.3  # blocked until the holder let go


def test_the_first_call_runs_where_no_lock_can_be_taken(monkeypatch):
    def refuse(handle, operation):
        raise OSError(errno.ENOLCK, "no locks on this file system")

    monkeypatch.setattr(fcntl, "flock", refuse)
    call = FixedTypes(njit(lambda x: x + 1.0))
    assert call(np.float64(1.0)) == 2.0  # compiled unlocked, not an error
    assert call(np.float64(2.0)) == 3.0
    made = {}
    exec("def same(x):\n    return x", made)  # code with no source file (as typed at a prompt)
    assert compiled_call._lock_file(njit(made["same"])) is None  # no folder of its own: no lock
