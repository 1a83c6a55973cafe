"""`formation evaluate` scores episodes by the environment's own rules: its per-episode metrics
equal what the PettingZoo env reports for the same episode and actions."""

import warnings
from pathlib import Path

import numpy as np
import pytest

import baselines
from formation_env import parallel_env
from formation_env.presets import get
from train.evaluate import run_episodes

FAST = {"sim": {"physics_dt": 1e-3, "control_dt": 0.02}}


def _through_pettingzoo(scenario, policy):
    """The metrics of train.evaluate, accumulated by hand from what the PettingZoo env returns
    when the same policy drives its followers."""
    env = parallel_env(scenario, action_type=policy.action_type)
    env.reset(seed=0)
    episodes = env.episodes
    policy.reset(episodes.view)
    cap = scenario.formation_broken_distance or 10.0
    series, e_l, e_psi, effort, reward = [], [], [], [], 0.0
    terminated = False
    for _ in range(scenario.max_steps):
        if terminated:
            series.append(cap)
            continue
        actions = np.clip(policy.act(episodes.view)[0] / episodes.action_scale, -1, 1)
        _, rewards, terms, _, infos = env.step(dict(zip(env.agents, actions, strict=True)))
        reward += np.mean(list(rewards.values()))
        terminated = any(terms.values())
        if terminated:
            series.append(cap)
            continue
        series.append(min(infos["follower_0"]["procrustes"], 1e6))
        e_l.append([i["distance_error"] for i in infos.values()])
        e_psi.append([i["bearing_error"] for i in infos.values()])
        effort.append(np.mean(np.sum(actions**2, axis=-1)))
    return {
        "procrustes_mean": np.mean(np.float32(series)),
        "procrustes_final": series[-1],
        "rms_distance_error": np.sqrt(np.mean(np.square(e_l))),
        "rms_bearing_error": np.sqrt(np.mean(np.square(e_psi))),
        "effort": np.mean(effort),
        "reward": reward / scenario.max_steps,
        "broken": float(terminated),
    }


@pytest.mark.parametrize(
    "preset, changes, follower, broken",
    [
        ("paper_b_mu07", {"episode_length": 4.0, **FAST}, "lpsi_io", 0.0),
        # B3: the slip-unaware laws on μ = 0.3 break the formation (d_P > 3 m)
        ("paper_b_mu03", {"formation_broken_distance": 3.0, **FAST}, "lpsi_io", 1.0),
        # robot discs of 2.7 m: 5.4 m between reference points collide as l -> 5 m
        ("paper_b_mu07", {"episode_length": 4.0, "collision_radius": 2.7, **FAST},
         "lpsi_kinematic", 1.0),
    ],
)  # fmt: skip
def test_evaluate_metrics_equal_the_pettingzoo_episode(preset, changes, follower, broken):
    scenario = get(preset).replace(**changes)
    policy = baselines.make(follower)
    evaluated = run_episodes(policy, scenario, episodes=1, seed=0)
    expected = _through_pettingzoo(scenario, baselines.make(follower))
    assert evaluated["broken"][0] == broken == expected["broken"]
    for name, value in expected.items():
        assert evaluated[name][0] == pytest.approx(value, rel=1e-6, abs=1e-9), name


def test_evaluate_warns_when_scoring_a_model_on_its_selection_episodes():
    import agents
    from train.evaluate import evaluate

    root = Path(__file__).resolve().parents[1]
    shipped = agents.load(root / "agents" / "pretrained" / "ppo_unicycle.zip")
    assert shipped.metadata["eval_seed"] == 10_000
    short = get("held_out").replace(episode_length=0.1)
    with pytest.warns(UserWarning, match="selected .* on episodes of seed 10000"):
        evaluate([shipped], short, episodes=2, seed=10_000, progress=False)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = evaluate([shipped], short, episodes=2, progress=False)  # the default seed
    assert result["seed"] == 20_000


def test_worker_processes_give_the_same_evaluation_as_one_process():
    import agents
    from train.evaluate import evaluate

    root = Path(__file__).resolve().parents[1]
    model = str(root / "agents" / "pretrained" / "es_residual_lpsi_kinematic.npz")
    shipped = agents.load(root / "agents" / "pretrained" / "ppo_unicycle.zip")
    scenario = get("held_out").replace(episode_length=2.0)
    policies = ["lpsi_io", model, "itvsmc", shipped, "smc"]
    runs = [evaluate(policies, scenario, episodes=5, seed=7, progress=False, jobs=jobs)
            for jobs in (1, 2)]  # fmt: skip
    one, two = runs
    assert one["policies"] == two["policies"] == list(two["raw"]) == list(two["summary"])
    for label in one["policies"]:
        for name, value in one["raw"][label].items():
            np.testing.assert_array_equal(value, two["raw"][label][name], err_msg=label)
    assert one["summary"] == two["summary"]
    # after this process ran the threaded kernel (32 formations and more) the workers still
    # start (they are spawned, not forked); their warnings reach the caller
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # itvsmc's infeasible-design notice, checked below
        big = evaluate(["lpsi_io", "itvsmc"], scenario.replace(episode_length=0.2),
                       episodes=40, seed=1, progress=False, jobs=1)  # fmt: skip
    with pytest.warns(UserWarning) as caught:
        again = evaluate(["lpsi_io", "itvsmc"], scenario.replace(episode_length=0.2),
                         episodes=40, seed=1, progress=False, jobs=2)  # fmt: skip
    for label in big["policies"]:
        np.testing.assert_array_equal(big["raw"][label]["reward"], again["raw"][label]["reward"])
    with warnings.catch_warnings(record=True) as here:
        warnings.simplefilter("always")
        evaluate(["itvsmc"], scenario.replace(episode_length=0.2), episodes=40, seed=1,
                 progress=False, jobs=1)  # fmt: skip
    assert {str(w.message) for w in here} <= {str(w.message) for w in caught}
    with pytest.raises(FileNotFoundError, match="no saved model"):  # before any worker starts
        evaluate(["lpsi_io", "itvsmc", "runs/none.zip"], scenario, episodes=1, progress=False,
                 jobs=2)  # fmt: skip
    with pytest.raises(ValueError, match="jobs = 0"):
        evaluate(["lpsi_io"], scenario, episodes=1, progress=False, jobs=0)
    with pytest.raises(ValueError, match="unknown"):  # a bad name fails before any worker starts
        evaluate(["lpsi_io", "no_such_law"], scenario, episodes=1, progress=False, jobs=2)


_FORKED_RUN = """
import json, sys
import numpy as np
import train.evaluate as E
from formation_env.presets import get
seen, chosen = [], E.start_method
E.start_method = lambda: seen.append(chosen()) or seen[-1]  # how the workers really start
scenario = get("held_out").replace(episode_length=0.4)
for _ in range(2):  # a second call in the process forks too (no thread left behind)
    out = E.evaluate(["lpsi_io", "itvsmc", "smc"], scenario, episodes=6, seed=3,
                     progress=True, jobs=int(sys.argv[1]))
raw = {k: {n: np.asarray(v).tolist() for n, v in m.items()} for k, m in out["raw"].items()}
print(json.dumps({"methods": seen, "raw": raw}))
"""


def test_forked_workers_give_the_same_evaluation_as_one_process():
    import json
    import subprocess
    import sys

    runs = []
    for jobs in (1, 2):
        done = subprocess.run([sys.executable, "-W", "ignore", "-c", _FORKED_RUN, str(jobs)],
                              capture_output=True, text=True, timeout=600, check=True)  # fmt: skip
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
        assert "evaluate" in done.stderr  # the progress bar, fed by the workers too
        assert "100%" in done.stderr
    assert runs[0]["methods"] == []  # jobs=1: no workers
    expected = "fork" if sys.platform.startswith("linux") else "spawn"
    assert runs[1]["methods"] == [expected, expected]
    assert runs[0]["raw"] == runs[1]["raw"]


def test_workers_are_spawned_where_a_fork_is_not_safe(monkeypatch):
    import sys
    import threading

    from numba.np.ufunc import parallel

    from train.evaluate import start_method

    monkeypatch.setattr(parallel, "_is_initialized", False)
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.delitem(sys.modules, "torch", raising=False)
    assert start_method() == ("fork" if sys.platform.startswith("linux") else "spawn")
    monkeypatch.setitem(sys.modules, "torch", object())
    assert start_method() == "spawn"  # torch imported (its threads may have run)
    monkeypatch.delitem(sys.modules, "torch")
    monkeypatch.setattr(threading, "active_count", lambda: 2)
    assert start_method() == "spawn"  # another thread runs
    monkeypatch.setattr(threading, "active_count", lambda: 1)
    monkeypatch.setattr(parallel, "_is_initialized", True)
    assert start_method() == "spawn"  # the threaded kernel has run here


def test_the_main_process_runs_on_one_kernel_thread_while_the_workers_run(monkeypatch):
    import numba

    import train.evaluate as evaluation

    threads, run = [], evaluation.run_episodes

    def recorded(*args, **kwargs):
        threads.append(numba.get_num_threads())
        return run(*args, **kwargs)

    monkeypatch.setattr(evaluation, "run_episodes", recorded)
    scenario = get("held_out").replace(episode_length=0.2)
    policies = [baselines.make("lpsi_slip"), "lpsi_io"]  # a Policy object runs in this process
    before = numba.get_num_threads()
    runs = [evaluation.evaluate(policies, scenario, episodes=40, seed=2, progress=False, jobs=jobs)
            for jobs in (1, 2)]  # fmt: skip
    assert numba.get_num_threads() == before  # restored
    assert threads[-1] == 1 and threads[0] == before  # jobs=2: one thread beside the workers
    for label in runs[0]["policies"]:
        for name, value in runs[0]["raw"][label].items():
            np.testing.assert_array_equal(value, runs[1]["raw"][label][name], err_msg=label)
