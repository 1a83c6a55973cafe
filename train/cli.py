"""``formation train`` and ``formation evaluate`` (registered by train.command)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parsers(sub) -> None:
    t = sub.add_parser("train", help="train RL followers with Stable-Baselines3")
    t.add_argument("--algo", choices=["ppo", "sac", "td3"], default=None)
    t.add_argument("--scenario", default=None, help="preset or .yaml/.json (default: random)")
    t.add_argument("--timesteps", type=int, default=None, help="total timesteps (follower slots)")
    t.add_argument("--num-formations", type=int, default=None, dest="num_formations")
    t.add_argument("--seed", type=int, default=None)
    t.add_argument("--out", default=None, help="run folder (default: runs/ppo)")
    t.add_argument("--config", default=None, help="YAML/JSON TrainConfig (flags override it)")
    t.add_argument("--residual", default=None, help="learn a residual on this baseline")
    t.add_argument("--resume", action="store_true", help="continue OUT/final_model.zip")
    t.add_argument("--no-progress", action="store_true", help="no progress bar")
    t.set_defaults(func=_train)

    e = sub.add_parser("evaluate", help="evaluate policies on held-out scenarios")
    e.add_argument(
        "--policies",
        default="lpsi_io,lpsi_slip,itvsmc",
        help="comma-separated baseline names and/or saved model paths (.zip)",
    )
    e.add_argument("--scenarios", default="held_out", help="comma-separated scenario names")
    e.add_argument("--episodes", type=int, default=64)
    e.add_argument(
        "--seed",
        type=int,
        default=20_000,
        help="episode seed (default 20000; training selects checkpoints on 10000, its eval_seed)",
    )
    e.add_argument("--out", default="results/evaluation", help="output folder")
    e.set_defaults(func=_evaluate)


def _train(args: argparse.Namespace) -> int:
    from train.config import TrainConfig
    from train.run import train

    flags = {
        "algo": args.algo,
        "scenario": args.scenario,
        "timesteps": args.timesteps,
        "num_formations": args.num_formations,
        "seed": args.seed,
        "out": args.out,
        "progress_bar": False if args.no_progress else None,
    }
    if args.config:
        config = TrainConfig.from_file(args.config, **flags)
    else:
        config = TrainConfig.from_dict({k: v for k, v in flags.items() if v is not None})
    if args.residual:
        config.env = {**config.env, "residual": args.residual}
    summary = train(config, resume=args.resume)
    print(json.dumps(summary, indent=2))
    print(f"wrote {config.out}/final_model.zip, best_model.zip, evaluations.json, summary.json")
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    from train import report
    from train.evaluate import evaluate

    policies = [p.strip() for p in args.policies.split(",") if p.strip()]
    out = Path(args.out)
    for scenario in [s.strip() for s in args.scenarios.split(",") if s.strip()]:
        results = evaluate(policies, scenario, episodes=args.episodes, seed=args.seed)
        folder = out / results["scenario"] if "," in args.scenarios else out
        folder.mkdir(parents=True, exist_ok=True)
        text = report.markdown(results)
        (folder / "results.md").write_text(text)
        (folder / "results.json").write_text(json.dumps(report.to_json(results), indent=1))
        written = report.figures(results, folder)
        print(text)
        print(f"wrote {folder}/results.md, results.json, " + ", ".join(p.name for p in written))
    return 0


if __name__ == "__main__":
    sys.exit(0)
