"""The threaded kernel's OpenMP threads wait passively unless the user chose otherwise."""

import os
import subprocess
import sys

import pytest


def _policy_after_import(environment):
    code = "import os, formation_env; print(os.environ['OMP_WAIT_POLICY'])"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = {**environment, "PYTHONPATH": root + os.pathsep + environment.get("PYTHONPATH", "")}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True)  # fmt: skip
    return done.stdout.strip()


def test_importing_the_package_sets_a_passive_wait_unless_chosen():
    environment = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    assert _policy_after_import(environment) == "PASSIVE"
    assert _policy_after_import({**environment, "OMP_WAIT_POLICY": "ACTIVE"}) == "ACTIVE"


def test_the_thread_blocks_set_and_restore_the_kernels_and_pytorchs_threads():
    import numba

    torch = pytest.importorskip("torch")
    from train.kernel_threads import kernel_threads, torch_threads

    torch.set_num_threads(2)
    kernel = numba.get_num_threads()
    with kernel_threads(1), torch_threads(1):
        assert (numba.get_num_threads(), torch.get_num_threads()) == (1, 1)
    assert (numba.get_num_threads(), torch.get_num_threads()) == (kernel, 2)
    with pytest.raises(RuntimeError), torch_threads(1):
        raise RuntimeError  # restored after an exception too
    assert torch.get_num_threads() == 2
    with torch_threads(None):
        assert torch.get_num_threads() == 2
