"""``formation train`` and ``formation evaluate`` (registered by train.command)."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path


def add_parsers(sub) -> None:
    from train.config import TrainConfig  # a plain dataclass: cheap

    d = TrainConfig()
    t = sub.add_parser(
        "train", help="train RL followers with Stable-Baselines3 or Ray RLlib",
        description="Train follower policies (parameter sharing: one network for every "
        "follower) and write the learning curve (docs/training.md). The default, --algo es, is "
        "the shipped recipe: evolution strategies on paired episodes for a residual on "
        "lpsi_kinematic, 10 minutes, options from ESConfig (train/es.py). --algo ppo|sac|td3 "
        "trains with Stable-Baselines3 on the batched VecEnv and keeps the best checkpoint on "
        "held-out episodes, options from TrainConfig (train/config.py). A --config file's "
        "values come first, the flags given override them. "
        "--backend rllib trains PPO on Ray RLlib instead (IPPO, or MAPPO with "
        "--centralised-critic), its defaults RLlibConfig's (train/rllib/config.py); "
        "docs/distributed.md.",
    )  # fmt: skip
    t.add_argument("--algo", choices=["es", "ppo", "sac", "td3"], default=None,
                   help="es: the shipped recipe, evolution strategies on paired episodes for a "
                   "residual on lpsi_kinematic, 10 min (train/es.py); ppo/sac/td3: "
                   "Stable-Baselines3 (default: es, or the --config file's algo, ppo when it "
                   "names none)")  # fmt: skip
    t.add_argument("--minutes", type=float, default=None,
                   help="wall-clock limit of the run (default: the config's; es: 10)")  # fmt: skip
    t.add_argument(
        "--scenario",
        default=None,
        help=f"training scenario, preset or .yaml/.json (default: es random_ice, SB3 {d.scenario})",
    )
    t.add_argument(
        "--timesteps",
        type=int,
        default=None,
        help=f"total timesteps, in follower slots (default: {d.timesteps:_})",
    )
    t.add_argument("--num-formations", type=int, default=None, dest="num_formations",
                   help="formations simulated in parallel, each giving one slot per follower "
                   f"(default: {d.num_formations})")  # fmt: skip
    t.add_argument("--seed", type=int, default=None, help=f"training seed (default: {d.seed})")
    t.add_argument("--out", default=None, help=f"run folder (default: es runs/es, SB3 {d.out})")
    t.add_argument(
        "--config",
        default=None,
        help="YAML/JSON of ESConfig fields with algo: es (train/es.py), or of TrainConfig "
        "fields (train/config.py); flags given override it",
    )
    t.add_argument("--residual", default=None, help="learn a residual on this baseline")
    t.add_argument("--resume", action="store_true",
                   help="continue OUT/final_model.zip (rllib: OUT/checkpoint)")  # fmt: skip
    t.add_argument("--backend", choices=["sb3", "rllib"], default="sb3",
                   help="the training engine: Stable-Baselines3, or Ray RLlib's PPO "
                   "(docs/distributed.md; the rllib extra)")  # fmt: skip
    t.add_argument("--centralised-critic", action="store_true", dest="centralised_critic",
                   help="rllib: MAPPO, a critic that reads the formation's state")  # fmt: skip
    t.add_argument("--env-runners", type=int, default=None, dest="env_runners",
                   help="rllib: remote env runners, each stepping --num-formations "
                   "formations in one simulator (default: 0, the driver samples)")  # fmt: skip
    t.add_argument("--address", default=None,
                   help="rllib: join this Ray cluster (e.g. auto); default: start Ray "
                   "here")  # fmt: skip
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=_train)

    e = sub.add_parser(
        "evaluate", help="evaluate policies on held-out scenarios",
        description="Score follower policies (baseline names and/or saved models) on the SAME "
        "seeded episodes of each scenario: time-averaged Procrustes distance, l-psi errors, "
        "effort, reward and broken share, mean with 95%% confidence intervals; writes "
        "results.md, results.json and figures.",
    )  # fmt: skip
    e.add_argument(
        "--policies",
        default="lpsi_io,lpsi_slip,itvsmc",
        help="comma-separated follower baselines (`formation baselines`) and/or saved model "
        "paths (.zip; plain SB3 zips too)",
    )
    e.add_argument(
        "--scenarios",
        default="held_out",
        help="comma-separated scenario names or .yaml/.json files",
    )
    e.add_argument(
        "--sensor-noise",
        default=None,
        dest="sensor_noise",
        choices=["none", "low", "high"],
        help="the robots' sensor noise every policy meets (a Scenario.sensor_noise "
        "level; default: each scenario's own)",
    )
    e.add_argument(
        "--actuation-delay",
        type=int,
        default=None,
        dest="actuation_delay",
        help="control steps between every follower's command and its plant "
        "(default: each scenario's own)",
    )
    e.add_argument("--episodes", type=int, default=64, help="episodes per policy and scenario")
    e.add_argument(
        "--seed",
        type=int,
        default=20_000,
        help="episode seed (default 20000; training selects checkpoints on 10000, its eval_seed)",
    )
    e.add_argument("--out", default="results/evaluation", help="output folder")
    e.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="worker processes for the baselines named in --policies (saved models run in "
        "this process meanwhile; default: the cores; 1: everything here, one after another)",
    )
    e.add_argument(
        "--reference",
        default=None,
        help="the policy the others are compared with episode by episode (paired differences, "
        "Wilcoxon signed-rank; default: the first of --policies)",
    )
    e.set_defaults(func=_evaluate)

    p = sub.add_parser(
        "plot", help="draw the learning curve of training runs",
        description="Draw learning_curve.png (held-out mean d_P and broken share vs "
        "timesteps) from the evaluations.json of one or more training run folders.",
    )  # fmt: skip
    p.add_argument("runs", nargs="+", help="training run folders (each with evaluations.json)")
    p.add_argument(
        "--out", default=None, help="output image (None: RUN/learning_curve.png of the first run)"
    )
    p.add_argument(
        "--baseline",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a reference line, e.g. lpsi_kinematic=0.12 (repeatable)",
    )
    p.set_defaults(func=_plot)


def _train_rllib(args: argparse.Namespace) -> int:
    if args.algo not in (None, "ppo"):
        raise ValueError(f"--backend rllib trains PPO only; got --algo {args.algo}")
    if args.minutes is not None:
        raise ValueError("--minutes: not with --backend rllib (it runs for --timesteps)")
    try:
        import ray  # noqa: F401
    except ImportError:
        raise ValueError(
            '--backend rllib needs Ray RLlib: pip install -e ".[rllib]" (docs/distributed.md)'
        ) from None
    from train.rllib.config import RLlibConfig
    from train.rllib.run import train_rllib

    flags = {
        "scenario": args.scenario,
        "timesteps": args.timesteps,
        "num_formations": args.num_formations,
        "env_runners": args.env_runners,
        "seed": args.seed,
        "out": args.out,
        "address": args.address,
        "centralised_critic": True if args.centralised_critic else None,
    }
    data = _config_data(args.config)
    config = RLlibConfig.from_dict({**data, **{k: v for k, v in flags.items() if v is not None}})
    if args.residual:
        config.env = {**config.env, "residual": args.residual}
    summary = train_rllib(config, resume=args.resume)
    print(json.dumps(summary, indent=2))
    print(f"wrote {config.out}/checkpoint, policy.npz (formation evaluate --policies "
          f"lpsi_io,{config.out}), progress.jsonl, summary.json")  # fmt: skip
    return 0


def _config_data(filename: str | None) -> dict:
    """A --config file's fields (YAML or JSON), read once for every route."""
    if filename is None:
        return {}
    text = Path(filename).read_text()
    if filename.endswith((".yaml", ".yml")):
        import yaml

        return yaml.safe_load(text) or {}
    return json.loads(text)


def _train_es(args: argparse.Namespace, data: dict) -> int:
    given = {"--timesteps": args.timesteps, "--num-formations": args.num_formations,
             "--resume": args.resume}  # fmt: skip
    refused = [flag for flag, value in given.items() if value not in (None, False)]
    if refused:
        default = "" if args.algo or args.config else (
            "; the default algorithm is es: pass --algo ppo for Stable-Baselines3"
        )  # fmt: skip
        raise ValueError(
            f"{', '.join(refused)}: not with --algo es (it runs for --minutes or its "
            f"config's generations, on pairs x episodes formations: train/es.py){default}"
        )
    from train.es import ESConfig, train

    flags = {
        "scenario": args.scenario,
        "seed": args.seed,
        "out": args.out,
        "time_limit_minutes": args.minutes,
        "progress_bar": False if args.no_progress else None,
    }
    config = ESConfig.from_dict({**data, **{k: v for k, v in flags.items() if v is not None}})
    if args.residual:
        config.env = {**config.env, "residual": args.residual}
    summary = train(config)
    print(json.dumps(summary, indent=2))
    print(f"wrote {config.out}/es_model.npz (the kept policy; formation evaluate --policies "
          f"lpsi_kinematic,{config.out}/es_model.npz), final_model.npz, evaluations.json, "
          "summary.json")  # fmt: skip
    return 0


def _train(args: argparse.Namespace) -> int:
    if args.backend == "rllib":
        return _train_rllib(args)
    given = {"--centralised-critic": args.centralised_critic, "--env-runners": args.env_runners,
             "--address": args.address}  # fmt: skip
    rllib_only = [flag for flag, value in given.items() if value not in (None, False)]
    if rllib_only:
        raise ValueError(f"{', '.join(rllib_only)}: only with --backend rllib")
    data = _config_data(args.config)
    algo = args.algo or data.get("algo") or ("ppo" if args.config else "es")
    if algo == "es":
        return _train_es(args, {**data, "algo": "es"})
    from train.config import TrainConfig
    from train.run import train

    flags = {
        "algo": algo,
        "scenario": args.scenario,
        "timesteps": args.timesteps,
        "num_formations": args.num_formations,
        "seed": args.seed,
        "out": args.out,
        "time_limit_minutes": args.minutes,
        "progress_bar": False if args.no_progress else None,
    }
    config = TrainConfig.from_dict({**data, **{k: v for k, v in flags.items() if v is not None}})
    if args.residual:
        config.env = {**config.env, "residual": args.residual}
    summary = train(config, resume=args.resume)
    print(json.dumps(summary, indent=2))
    print(f"wrote {config.out}/final_model.zip, best_model.zip, evaluations.json, summary.json")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from formation_env.presets import get as get_scenario
    from train import paired, report
    from train.evaluate import evaluate

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    reference = args.reference if args.reference is not None else policies[0]
    if reference not in policies:
        raise ValueError(f"--reference {reference!r} is not one of --policies {policies}")
    out = Path(args.out)
    changes = {name: getattr(args, name) for name in ("sensor_noise", "actuation_delay")
               if getattr(args, name, None) is not None}  # fmt: skip
    for name in [s.strip() for s in args.scenarios.split(",") if s.strip()]:
        scenario = get_scenario(name).replace(**changes) if changes else name
        jobs = args.jobs if args.jobs is not None else len(os.sched_getaffinity(0))
        results = evaluate(policies, scenario, episodes=args.episodes, seed=args.seed, jobs=jobs)
        folder = out / results["scenario"] if "," in args.scenarios else out
        folder.mkdir(parents=True, exist_ok=True)
        text = report.markdown(results)
        if len(policies) > 1:
            results["paired"] = {"reference": reference,
                                 "policies": paired.paired(results["raw"], reference)}  # fmt: skip
            text += "\n" + paired.markdown(results["paired"]["policies"], reference)
        (folder / "results.md").write_text(text)
        (folder / "results.json").write_text(json.dumps(report.to_json(results), indent=1))
        written = report.figures(results, folder)
        print(text)
        print(f"wrote {folder}/results.md, results.json, " + ", ".join(p.name for p in written))
    return 0


def _plot(args: argparse.Namespace) -> int:
    from train import report

    runs = {}
    for folder in map(Path, args.runs):
        if not (folder / "evaluations.json").is_file():
            raise FileNotFoundError(f"{folder} has no evaluations.json (a `formation train` run)")
        runs[folder.name if folder.name not in runs else str(folder)] = folder
    lines = {}
    for item in args.baseline:
        name, _, value = item.partition("=")
        try:
            lines[name] = float(value)
        except ValueError:
            raise ValueError(f"--baseline {item!r}: expected NAME=VALUE (metres)") from None
    out = Path(args.out) if args.out else Path(args.runs[0]) / "learning_curve.png"
    report.learning_curve(runs, out, lines)
    print(f"wrote {out}")
    return 0
