"""Figures of docs/beyond.md and docs/estimation.md (matplotlib, Agg; PNG files)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.linalg import expm

import baselines
from baselines.lpsi import rate_matched_gains
from baselines.reproduction.figures import _pyplot
from baselines.rollout import rollout
from formation_env import estimation
from formation_env.dynamics.quantities import slip_angle, slip_ratios
from formation_env.presets import get as get_scenario

PAPER_GAINS = (50.0, 200.5, 102.0)


def sampled_radius(gains: tuple[float, float, float], control_dt: float) -> float:
    """Spectral radius of the l-ψ error loop e⃛ = ν, ν = −k_p e − k_v ė − k_i ë, under a
    zero-order hold of ``control_dt`` (a triple integrator, exactly discretised): > 1 is an
    unstable sampled loop."""
    kp, kv, ki = gains
    block = np.zeros((4, 4))
    block[0, 1] = block[1, 2] = block[2, 3] = control_dt
    step = expm(block)
    closed = step[:3, :3] - step[:3, 3:] @ np.array([[kp, kv, ki]])
    return float(np.abs(np.linalg.eigvals(closed)).max())


def diagnosis(out_dir: Path, episode: int = 17, seed: int = 20000, episodes: int = 128) -> Path:
    """beyond_lpsi_slip_rate.png: the sampled loop's spectral radius against the control step,
    and one held-out episode that paper B's gains break at 50 Hz (torques, d_P): episode
    ``episode`` of ``episodes`` drawn with ``seed``, as ``formation evaluate`` draws them."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    steps = np.geomspace(1e-3, 4e-2, 60)
    paper = [sampled_radius(PAPER_GAINS, t) for t in steps]
    axes[0].plot(steps * 1e3, paper, color="tab:red", label="paper B's gains")
    axes[0].plot(steps * 1e3, [sampled_radius(rate_matched_gains(t), t) for t in steps],
                 color="tab:blue", label="rate-matched (default)")  # fmt: skip
    axes[0].axhline(1.0, color="k", lw=0.8, ls="--")
    axes[0].axvline(20.0, color="0.6", lw=0.8)
    axes[0].set(xscale="log", xlabel="control step (ms)", ylabel="spectral radius",
                title="sampled l-ψ loop (> 1: unstable)")  # fmt: skip
    axes[0].legend()
    scenario = get_scenario("held_out")
    for gains, label, color in ((PAPER_GAINS, "paper B's gains", "tab:red"),
                                (None, "rate-matched", "tab:blue")):  # fmt: skip
        torques = []

        def hook(view, sim, torques=torques):
            torques.append(np.array(view.last_action[episode, 1:]))

        run = rollout(scenario, baselines.make(scenario.leader_policy, scenario=scenario),
                      baselines.make("lpsi_slip", gains=gains), batch_size=episodes,
                      seed=seed, hook=hook)  # fmt: skip
        tau = np.array(torques)
        worst = int(np.argmax(np.abs(tau).max(axis=0).sum(axis=1)))
        time = run.time[1 : len(tau) + 1]
        axes[1].plot(time[:150], tau[:150, worst, 0], color=color, lw=0.9,
                     label=f"{label}, follower {worst + 1}, right wheel")  # fmt: skip
        axes[2].plot(run.time, np.minimum(run.procrustes[:, episode], 20), color=color, label=label)
    axes[1].set(xlabel="t (s)", ylabel="τ (N·m)", title="torque, first 3 s")
    axes[1].legend(fontsize=8)
    axes[2].set(xlabel="t (s)", ylabel="d_P (m)", yscale="log",
                title=f"held-out episode {episode} at 50 Hz")  # fmt: skip
    axes[2].legend()
    fig.tight_layout()
    path = out_dir / "beyond_lpsi_slip_rate.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def estimator_traces(out_dir: Path, seconds: float = 25.0) -> Path:
    """estimation_traces.png: slip ratio, slip angle and μ̂ against the truth on paper B's L at
    μ = 0.3 (lpsi_io followers), with exact and with noisy sensors."""
    plt = _pyplot()
    scenario = get_scenario("paper_b_mu03")
    steps = int(round(seconds / scenario.sim.control_dt))
    cases = (("exact sensors", estimation.Sensors(ground_speed_noise=0.0)),
             ("noisy sensors", estimation.Sensors(encoder_noise=0.05, gyro_noise=0.01,
                                                  accelerometer_noise=0.1)))  # fmt: skip
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True)
    for column, (label, sensors) in enumerate(cases):
        estimator = estimation.SlipEstimator(sensors, seed=0)
        rows = []

        def hook(view, sim, estimator=estimator, rows=rows):
            e = estimator.update(view)[0, 1].copy()
            state = sim.state[0, 1]
            robot, traction = scenario.robot, scenario.traction
            truth = (*slip_ratios(state, robot, traction), slip_angle(state, robot, traction),
                     view.mu[0, 1])  # fmt: skip
            rows.append((view.time[0], e, truth))

        rollout(scenario, baselines.make("leader_io", scenario=scenario),
                baselines.make("lpsi_io"), steps=steps, hook=hook)  # fmt: skip
        t = np.array([r[0] for r in rows])
        guess = np.array([r[1] for r in rows])
        truth = np.array([r[2] for r in rows])
        for row, (index, name, channel) in enumerate(
            ((0, "slip ratio, right wheel", estimation.SLIP_RIGHT),
             (2, "slip angle (rad)", estimation.SLIP_ANGLE), (3, "μ", estimation.MU))
        ):  # fmt: skip
            ax = axes[row, column]
            ax.plot(t, truth[:, index], color="k", lw=1.4, label="truth")
            ax.plot(t, guess[:, channel], color="tab:orange", lw=0.9, label="estimate")
            ax.set(ylabel=name)
            if row == 0:
                ax.set_title(f"follower 1, {label}")
                ax.legend(fontsize=8)
        axes[2, column].set(xlabel="t (s)", ylim=(0, 1))
    fig.tight_layout()
    path = out_dir / "estimation_traces.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def estimator_error_vs_mu(out_dir: Path, episodes: int = 64, seed: int = 20000) -> Path:
    """estimation_error_vs_mu.png: per held-out episode (lpsi_io followers, noisy sensors as
    in estimator_traces), the median slip-ratio error and the median |μ̂ − μ| over the second
    half, against the episode's μ."""
    plt = _pyplot()
    scenario = get_scenario("held_out")
    sensors = estimation.Sensors(encoder_noise=0.05, gyro_noise=0.01, accelerometer_noise=0.1)
    estimator = estimation.SlipEstimator(sensors, seed=seed)
    slip_error, mu_error = [], []

    def hook(view, sim):
        e = estimator.update(view)[:, 1:]
        truth = slip_ratios(sim.state[:, 1:], scenario.robot, scenario.traction)
        slip_error.append(np.abs(e[..., [estimation.SLIP_RIGHT, estimation.SLIP_LEFT]] - truth))
        mu_error.append(np.abs(e[..., estimation.MU] - view.mu[:, 1:]))

    rollout(scenario, baselines.make(scenario.leader_policy, scenario=scenario),
            baselines.make("lpsi_io"), batch_size=episodes, seed=seed, hook=hook)  # fmt: skip
    half = len(mu_error) // 2
    slip = np.median(np.array(slip_error)[half:], axis=(0, 2, 3))
    mu = np.median(np.array(mu_error)[half:], axis=(0, 2))
    base = get_mu(scenario, episodes, seed)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    axes[0].scatter(base, slip, s=12)
    axes[0].set(xlabel="μ of the episode", ylabel="median |slip-ratio error|", yscale="log",
                title="slip ratio, second half of each episode")  # fmt: skip
    axes[1].scatter(base, mu, s=12, color="tab:orange")
    axes[1].set(xlabel="μ of the episode", ylabel="median |μ̂ − μ|",
                title="friction peak, second half of each episode")  # fmt: skip
    fig.tight_layout()
    path = out_dir / "estimation_error_vs_mu.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def get_mu(scenario, episodes: int, seed: int) -> np.ndarray:
    """The base μ of each of ``episodes`` formations drawn by ``BatchSim(scenario, episodes,
    seed)``."""
    from formation_env.sim import BatchSim

    return BatchSim(scenario, batch_size=episodes, seed=seed).base_mu.copy()
