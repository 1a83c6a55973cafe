"""The ``formation`` command line. It sits above everything it calls (the core, the baselines,
the agents and training), so it lives in the top layer; sub-commands import what they need
lazily, so ``formation --help`` loads nothing heavy."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _reproduce(args: argparse.Namespace) -> int:
    from baselines.reproduction import runner

    papers = list(runner.PAPERS) if args.paper == "all" else [args.paper]
    results = runner.run(papers, Path(args.out), jobs=args.jobs)
    from baselines.reproduction import table

    print(table.markdown(results))
    print(
        f"wrote {Path(args.out) / 'results.json'}, results.md and {len(results['figures'])} figures"
    )
    failed = [k for k, v in {**results.get("checks_b", {}), **results.get("checks_a", {})}.items()
              if not v.get("passed", True)]  # fmt: skip
    if failed:
        print(f"reproduction criteria failed (docs/reproduction.md): {failed}", file=sys.stderr)
        return 1
    return 0


def _scenarios(args: argparse.Namespace) -> int:
    from formation_env.presets import available

    for name, text in available().items():
        print(f"{name:18s} {text}")
    return 0


def _baselines(args: argparse.Namespace) -> int:
    import baselines

    for name, text in baselines.available().items():
        print(f"{name:16s} {text}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="formation", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run the papers' reference experiments")
    rep.add_argument("paper", nargs="?", default="paper-b", choices=["paper-a", "paper-b", "all"])
    rep.add_argument("--out", default="results", help="output folder (default: results/)")
    rep.add_argument("--jobs", type=int, default=None, help="worker processes (default: cores)")
    rep.set_defaults(func=_reproduce)
    sub.add_parser("scenarios", help="list the scenario presets").set_defaults(func=_scenarios)
    sub.add_parser("baselines", help="list the baseline policies").set_defaults(func=_baselines)
    from train import render_command  # cheap: loads nothing heavy until the command runs

    render_command.add_parser(sub)
    from train import cli as train_cli  # its commands need the `train` extra only when run

    train_cli.add_parsers(sub)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
