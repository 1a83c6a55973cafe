"""The ``formation`` command line. It sits above everything it calls (the core, the baselines,
the agents and training), so it lives in the top layer; sub-commands import what they need
lazily, so ``formation --help`` loads nothing heavy."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def _reproduce(args: argparse.Namespace) -> int:
    if args.paper == "beyond":
        from baselines.reproduction import beyond

        rows = beyond.reproduce(Path(args.out), episodes=args.episodes)
        print(beyond.table(rows))
        print(f"wrote {Path(args.out) / 'beyond.md'}, beyond.json and 3 figures")
        return 0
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


DESCRIPTION = """formation-env: leader-follower formation control of wheeled mobile robots with
wheel slip. Reproduce the papers' experiments, list the scenarios and baseline controllers,
render a run to a video, train RL followers and evaluate policies on held-out episodes."""

EPILOG = """examples:
  formation reproduce paper-b             paper B's experiments -> results/
  formation reproduce beyond --out results/beyond   estimated slip, robust loop, mismatch
  formation evaluate --policies lpsi_io,lpsi_kinematic --episodes 16
  formation render paper_b_mu07 --policy lpsi_io --out b2.mp4 --seconds 10
  formation train --timesteps 200000 --out runs/ppo
  formation plot runs/ppo                 the learning curve of a training run
Run `formation COMMAND --help` for a command's options (with their defaults)."""


class _Defaults(argparse.ArgumentDefaultsHelpFormatter):
    """Shows each option's default, except None and False (flags, and options whose help
    says what leaving them out means)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.default in (None, False) or "default" in (action.help or ""):
            return action.help or ""
        return super()._get_help_string(action)


def _build() -> tuple[argparse.ArgumentParser, dict[str, argparse.ArgumentParser]]:
    parser = argparse.ArgumentParser(
        prog="formation", description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )  # fmt: skip
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    rep = sub.add_parser(
        "reproduce", help="run the papers' reference experiments",
        description="Run the reference experiments of paper A (ITVSMC, kinematic) and/or paper "
        "B (l-psi control with wheel slip), check them against the reproduction criteria "
        "(docs/reproduction.md) and write results.json, results.md and the figures.",
    )  # fmt: skip
    rep.add_argument("paper", nargs="?", default="paper-b",
                     choices=["paper-a", "paper-b", "all", "beyond"],
                     help="which paper's experiments; beyond: paper B's future work "
                     "(estimated slip, robust outer loop, mismatch; docs/beyond.md)")  # fmt: skip
    rep.add_argument("--episodes", type=int, default=128,
                     help="held-out episodes per policy (beyond only)")  # fmt: skip
    rep.add_argument("--out", default="results", help="output folder")
    rep.add_argument("--jobs", type=int, default=None, help="worker processes (default: the cores)")
    rep.set_defaults(func=_reproduce)
    sub.add_parser(
        "scenarios", help="list the scenario presets",
        description="List the scenario presets (a .yaml/.json file works wherever a name does).",
    ).set_defaults(func=_scenarios)  # fmt: skip
    sub.add_parser(
        "baselines", help="list the baseline policies",
        description="List the scripted baseline policies: role, action type, plants, model.",
    ).set_defaults(func=_baselines)  # fmt: skip
    from train import render_command  # cheap: loads nothing heavy until the command runs

    render_command.add_parser(sub)
    from train import cli as train_cli  # its commands need the `train` extra only when run

    train_cli.add_parsers(sub)
    width = max(len(a.dest) for a in sub._choices_actions)
    parser.description += "\n\ncommands:\n" + "\n".join(
        f"  {a.dest:{width}s}  {a.help}" for a in sub._choices_actions
    )
    sub.help = argparse.SUPPRESS  # listed above: argparse's own listing wraps badly
    for command in sub.choices.values():
        command.formatter_class = _Defaults
        command.add_argument("--debug", action="store_true",
                             help="show the full traceback of an error")  # fmt: skip
    return parser, dict(sub.choices)


def _required_later(commands: dict[str, argparse.ArgumentParser]) -> dict[str, list]:
    """Required options are checked after unknown flags, so that a misspelled ``--polcy`` is
    reported as unknown (with a suggestion) rather than as a missing ``--policy``."""
    later = {}
    for name, command in commands.items():
        later[name] = [a for a in command._actions if a.required and a.option_strings]
        for action in later[name]:
            action.required = False
    return later


def _unknown(command: argparse.ArgumentParser, unknown: list[str]) -> str:
    import difflib

    flags = [f for a in command._actions for f in a.option_strings if f.startswith("--")]
    text = "unrecognized arguments: " + " ".join(unknown)
    for word in unknown:
        close = difflib.get_close_matches(word.split("=")[0], flags, n=1)
        if word.startswith("-") and close:
            text += f" (did you mean {close[0]}?)"
    return text


def _user_error(error: BaseException) -> bool:
    """What the commands raise for bad input — plain ValueError (unknown names, ranges),
    the package's own typed errors, a missing or unreadable file — not a library's own
    ValueError subclass (numpy's LinAlgError, …), which stays a traceback."""
    from agents.model_files import ModelFileError
    from formation_env.episode import UnknownOptionError
    from formation_env.field_types import ScenarioError

    ours = (ScenarioError, ModelFileError, UnknownOptionError)
    return type(error) is ValueError or isinstance(error, ours) or isinstance(error, OSError)


_command_run: str | None = None
"""The command :func:`main` ran last (for :func:`entry`)."""


def main(argv: list[str] | None = None) -> int:
    parser, commands = _build()
    later = _required_later(commands)
    args, unknown = parser.parse_known_args(argv)
    command = commands[args.command]
    if unknown:
        command.error(_unknown(command, unknown))
    missing = [a.option_strings[0] for a in later[args.command] if getattr(args, a.dest) is None]
    if missing:
        command.error(f"the following arguments are required: {', '.join(missing)}")
    global _command_run
    _command_run = args.command
    try:
        return args.func(args)
    except (ValueError, OSError) as error:  # the user's input: one line, no traceback
        if args.debug or not _user_error(error):
            raise
        print(f"formation {args.command}: error: {error} (--debug shows the traceback)",
              file=sys.stderr)  # fmt: skip
        return 1
    except KeyboardInterrupt:
        print(f"formation {args.command}: interrupted", file=sys.stderr)
        return 130


FAST_EXIT = frozenset({"evaluate"})
"""Commands whose process ends without the interpreter's teardown (:func:`entry`)."""


def entry() -> None:
    """The ``formation`` console script: :func:`main`, then the exit. After a command of
    :data:`FAST_EXIT` the process ends at once (``os._exit``, stdout and stderr flushed first)
    instead of tearing the interpreter down: with PyTorch, SB3, numba and matplotlib loaded
    that took 0.7–1.2 s of a 10 s ``formation evaluate``. Everything such a command writes is
    closed by then and its worker processes joined; an exception still ends the normal way
    (its traceback, atexit handlers)."""
    code = main()
    if _command_run in FAST_EXIT:
        try:
            for stream in (sys.stdout, sys.stderr):
                stream.flush()
        except (AttributeError, ValueError, OSError):  # no, closed or broken stream
            sys.exit(code)  # the normal exit, as without the fast one
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # python -m train.command: the normal exit (profilers, coverage)
    sys.exit(main())
