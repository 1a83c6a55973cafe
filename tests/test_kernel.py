"""The compiled kernel against a plain-Python RK4 of the numpy RHS and a Python PI loop."""

import numpy as np
import pytest

from formation_env import BatchSim, SimParams, get_scenario
from formation_env.dynamics import rigid, slip


def _python_control_step(plant, state, action, mode, integral, scenario, mu):
    """One control step written out in Python: PI (if unicycle) + RK4 per substep."""
    robot, sim, loop = scenario.robot, scenario.sim, scenario.inner_loop
    dt = sim.physics_dt
    if plant == "slip":
        f = lambda z, u: slip.derivatives(z, u, robot, scenario.traction, mu)  # noqa: E731
        wheels = slice(6, 8)
    else:
        f = lambda z, u: rigid.derivatives(z, u, robot)  # noqa: E731
        wheels = slice(3, 5)
    z, integral = state.copy(), integral.copy()
    for _ in range(sim.substeps):
        if mode == "torque":
            u = np.clip(action, -robot.torque_max, robot.torque_max)
        else:
            v = np.clip(action[0], -robot.speed_max, robot.speed_max)
            w = np.clip(action[1], -robot.turn_rate_max, robot.turn_rate_max)
            ref = np.array([v + robot.half_axle * w, v - robot.half_axle * w]) / robot.wheel_radius
            error = ref - z[wheels]
            windup = robot.torque_max / loop.integral_gain
            integral = np.clip(integral + error * dt, -windup, windup)
            u = np.clip(
                loop.proportional_gain * error + loop.integral_gain * integral,
                -robot.torque_max,
                robot.torque_max,
            )
        k1 = f(z, u)
        k2 = f(z + 0.5 * dt * k1, u)
        k3 = f(z + 0.5 * dt * k2, u)
        k4 = f(z + dt * k3, u)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z, integral


@pytest.mark.parametrize("plant", ["rigid", "slip"])
@pytest.mark.parametrize("mode", ["torque", "unicycle"])
@pytest.mark.parametrize("batch", [1, 70])  # 70 formations: several chunks, threads, padding
def test_kernel_equals_python_rk4(plant, mode, batch, rng):
    scenario = get_scenario("paper_b_mu03").replace(
        plant=plant, sim=SimParams(physics_dt=1e-3, control_dt=0.01)
    )
    sim = BatchSim(scenario, batch_size=batch, seed=0, action_types=mode)
    scale = [8.0, 8.0] if mode == "torque" else [2.0, 1.5]
    for _ in range(3):
        actions = rng.uniform(-1, 1, size=(batch, 3, 2)) * scale
        before, integrals = sim.state.copy(), sim.integrals.copy()
        sim.step(actions)
        for b in range(0, batch, 23):
            for r in range(3):
                expected, integral = _python_control_step(
                    plant, before[b, r], actions[b, r], mode, integrals[b, r], scenario, 0.3
                )
                np.testing.assert_allclose(sim.state[b, r], expected, rtol=1e-11, atol=1e-11)
                np.testing.assert_allclose(sim.integrals[b, r], integral, rtol=1e-11, atol=1e-13)


PARALLEL_AFTER_SERIAL = """
import numpy as np
import numba.np.ufunc.parallel as parallel
from formation_env import BatchSim, get_scenario
scenario = get_scenario("paper_b_mu07")
BatchSim(scenario, batch_size=1).step(np.zeros((1, 3, 2)))  # the serial kernel first
assert not parallel._is_initialized
BatchSim(scenario, batch_size=64).step(np.zeros((64, 3, 2)))
print(parallel._is_initialized)
"""


def test_the_parallel_kernel_runs_in_parallel_after_the_serial_one():
    """numba's disk cache keyed both variants of one function alike, so the parallel kernel
    loaded the serial machine code once the serial one was cached (half speed on 2 cores).
    numba starts its thread pool on the first parallel region: it must have started."""
    import subprocess
    import sys

    run = subprocess.run(
        [sys.executable, "-c", PARALLEL_AFTER_SERIAL], capture_output=True, text=True, check=True
    )
    assert run.stdout.strip() == "True"


def _run(batch, fast, steps=40):
    scenario = get_scenario("paper_b_mu03").replace(
        sim=SimParams(physics_dt=1e-3, control_dt=0.02, fast_rhs=fast)
    )
    sim = BatchSim(scenario, batch_size=batch, seed=0)
    rng = np.random.default_rng(5)
    for _ in range(steps):
        action = rng.uniform(-4, 4, size=(1, 3, 2))
        sim.step(np.repeat(action, batch, axis=0))
    return sim.state.copy()


def test_the_phased_512_bit_slip_stage_gives_the_bits_of_the_one_loop_stage():
    """Below WIDE_LANES active lanes the one-loop stage runs, from there the phased one: the
    same formation gives the same bits in either (batch 1: 8 lanes, batch 20: 60 lanes)."""
    alone, among = _run(1, False), _run(20, False)
    assert np.array_equal(alone[0].view(np.uint64), among[0].view(np.uint64))
    assert np.array_equal(among[19].view(np.uint64), among[0].view(np.uint64))


def test_fast_rhs_is_an_opt_in_within_its_tolerance():
    """SimParams.fast_rhs (approximate atan/sin, ~1e-12 relative) moves 40 control steps of
    hard torques by far less than RK4's own error (~1e-6 relative), and not at all unless
    asked for."""
    exact, fast = _run(20, False), _run(20, True)
    assert not np.array_equal(exact, fast)
    np.testing.assert_allclose(fast, exact, rtol=1e-9, atol=1e-9)
    assert np.array_equal(fast[0], _run(1, True)[0])  # any batch size: the same code path


@pytest.mark.parametrize("batch", [1, 10])
def test_the_small_batch_kernel_gives_the_serial_kernels_bits(batch):
    from formation_env import BatchSim, get_scenario
    from formation_env.dynamics import kernel

    scenario = get_scenario("random")
    sims = [BatchSim(scenario, batch_size=batch, seed=3) for _ in range(2)]
    assert sims[0]._step_function.dispatcher is kernel.control_step_small
    sims[1]._step_function = type(sims[1]._step_function)(kernel.control_step_serial)
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = rng.uniform(-3, 3, (batch, scenario.num_robots, 2))
        for sim in sims:
            sim.step(actions)
    np.testing.assert_array_equal(sims[0].state, sims[1].state)


def _compiled_closures():
    """Every compiled, not inlined function reachable from the kernel's integrators' closure
    cells: {qualified name: set of the Python functions compiled under it}."""
    from numba.core.registry import CPUDispatcher

    from formation_env.dynamics import kernel

    names, seen = {}, set()
    todo = [
        getattr(kernel, n) for n in dir(kernel) if isinstance(getattr(kernel, n), CPUDispatcher)
    ]
    while todo:
        item = todo.pop()
        if isinstance(item, tuple):
            todo.extend(item)
            continue
        if not isinstance(item, CPUDispatcher) or id(item) in seen:
            continue
        seen.add(id(item))
        if item.targetoptions.get("inline") != "always":
            names.setdefault(item.py_func.__qualname__, set()).add(item.py_func)
        todo.extend(cell.cell_contents for cell in item.py_func.__closure__ or ())
    return names


def test_every_compiled_closure_of_the_kernel_has_a_name_of_its_own():
    """numba names cached machine code by qualified name and a per-process counter: two
    closures under one name, compiled in two processes, could share a symbol, and a process
    loading both linked one for both (the fast_rhs kernel ran the exact RHS)."""
    names = _compiled_closures()
    assert sum(1 for n in names if "<locals>" in n) >= 4 * 4 + 4  # the stages, the integrators
    shared = {n: len(f) for n, f in names.items() if len(f) > 1}
    assert not shared


HASHES = """
import hashlib, sys
import numpy as np
from formation_env import BatchSim, SimParams, get_scenario
for fast, batch in [(f == "fast", int(b)) for f, b in (a.split(":") for a in sys.argv[1:])]:
    scenario = get_scenario("paper_b_mu03").replace(
        sim=SimParams(physics_dt=1e-3, control_dt=0.02, fast_rhs=fast))
    sim = BatchSim(scenario, batch_size=batch, seed=0)
    rng = np.random.default_rng(5)
    for _ in range(5):
        sim.step(np.repeat(rng.uniform(-4, 4, size=(1, 3, 2)), batch, axis=0))
    print(hashlib.sha256(sim.state[0].tobytes()).hexdigest())
"""


@pytest.mark.slow
def test_kernels_compiled_in_different_processes_load_together_unmixed(tmp_path):
    """The exact kernel compiled in one process, the fast_rhs one in another (one cache
    folder); a third loads both (and compiles their serial chains around the cached chunk
    functions): each gives its own results, those of a process with a cache of its own."""
    import os
    import subprocess
    import sys

    def hashes(cache, *runs):
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / cache)}
        out = subprocess.run([sys.executable, "-c", HASHES, *runs], env=env, check=True,
                             capture_output=True, text=True)  # fmt: skip
        return out.stdout.split()

    (exact,) = hashes("shared", "exact:64")
    (fast,) = hashes("shared", "fast:64")
    together = hashes("shared", "exact:20", "fast:20", "exact:64", "fast:64")
    alone = hashes("own", "exact:20", "fast:20")
    assert exact != fast
    assert together == [*alone, exact, fast]
