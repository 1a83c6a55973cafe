"""``formation render``: a video of a scenario run by a scripted leader and a follower baseline.

    formation render paper_b_mu07 --policy lpsi_io --out b2.mp4 --seconds 10

Everything heavy (the simulator, the baselines, imageio) is imported when the command runs, so
registering the sub-command costs nothing.
"""

from __future__ import annotations

import argparse


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``render`` on the ``formation`` command's sub-parsers."""
    parser = subparsers.add_parser(
        "render",
        help="render a scenario run by baseline controllers to a .mp4 or .gif",
        description="Render a scenario run by a scripted leader and a follower baseline.",
    )
    parser.add_argument(
        "scenario", help="a preset name (see `formation scenarios`) or a .yaml/.json scenario file"
    )
    parser.add_argument("--policy", required=True, help="follower baseline (`formation baselines`)")
    parser.add_argument(
        "--leader", default=None,
        help="leader baseline; 'paired': the leader the source paper runs with --policy "
        "(lpsi_slip -> leader_slip, paper B's B4); None: the scenario's leader_policy",
    )  # fmt: skip
    parser.add_argument("--out", required=True, help="output video: file.mp4 or file.gif")
    parser.add_argument(
        "--seconds",
        type=float,
        default=None,
        help="simulated seconds (default: the scenario's episode length)",
    )
    parser.add_argument("--fps", type=float, default=25.0, help="video frames per second")
    parser.add_argument("--width", type=int, default=600, help="frame width, pixels")
    parser.add_argument("--height", type=int, default=600, help="frame height, pixels")
    parser.add_argument(
        "--view",
        default="follow",
        choices=["follow", "fit"],
        help="camera: follow the formation (30 m window) or fit the whole path",
    )
    parser.add_argument("--window", type=float, default=30.0, help="side of the follow window, m")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (randomised scenarios)")
    parser.set_defaults(func=run)
    return parser


def _leader(asked: str | None, followers, scenario) -> tuple[str, str]:
    """The leader's name and why it was chosen."""
    paired = type(followers).paired_leader
    if asked == "paired":
        if paired is None:
            return scenario.leader_policy, f"{followers.name} has no paired leader: the scenario's"
        return paired, f"the leader paired with {followers.name} in its source paper"
    if asked is not None:
        return asked, "--leader"
    why = f"scenario {scenario.name}'s leader_policy"
    if paired is not None and paired != scenario.leader_policy:
        why += f"; its paper pairs {followers.name} with {paired}: --leader paired"
    return scenario.leader_policy, why


def run(args: argparse.Namespace) -> int:
    """Run the rollout, rendering every round(1 / (fps · control_dt)) control steps, and write
    the video. Returns the process exit status."""
    from tqdm import tqdm

    import baselines
    from baselines.rollout import rollout
    from formation_env import presets
    from formation_env.render import Renderer, VideoWriter, check_video_path

    check_video_path(args.out)  # fail on a bad suffix before simulating
    if not 0.0 < args.fps <= 1000.0:
        raise ValueError(f"render: --fps {args.fps!r} is outside (0, 1000]")
    scenario = presets.get(args.scenario)
    dt = scenario.sim.control_dt
    seconds = scenario.episode_length if args.seconds is None else args.seconds
    if not dt <= seconds <= 1e6:
        raise ValueError(f"render: --seconds {seconds!r} is outside [{dt}, 1e6]")
    steps = int(round(seconds / dt))
    every = max(1, int(round(1.0 / (args.fps * dt))))
    followers = baselines.make(args.policy)
    leader_name, why = _leader(args.leader, followers, scenario)
    print(f"leader: {leader_name} ({why}); followers: {args.policy}")
    leader = baselines.make(leader_name, scenario=scenario)
    renderer = Renderer(
        scenario, width=args.width, height=args.height, view=args.view, window=args.window
    )
    with VideoWriter(args.out, fps=args.fps) as video:

        def hook(view, sim) -> None:
            if (int(sim.steps[0]) - 1) % every == 0:  # the first step's frame included
                video.append(renderer.frame(sim))

        with tqdm(total=steps, unit="step", desc=f"render {scenario.name}") as bar:
            trajectory = rollout(
                scenario,
                leader,
                followers,
                seed=args.seed,
                steps=steps,
                hook=hook,
                progress=bar.update,
            )
    speed = 1.0 / (args.fps * every * dt)
    note = "" if abs(speed - 1.0) < 1e-9 else f" (plays at {speed:.3g}x real time)"
    final = float(trajectory.procrustes[-1, 0])
    print(
        f"wrote {args.out}: {video.count} frames at {args.fps:g} fps{note}; "
        f"final d_P = {final:.3f} m"
    )
    return 0
