"""The `formation` command helps: whole sentences in its help, every option's default shown,
user errors as one line (no traceback) with a non-zero exit, misspelled flags named with a
suggestion in the sub-command's own usage, and it says which leader a render runs."""

import json

import pytest

from train.command import main

COMMANDS = ["reproduce", "scenarios", "baselines", "render", "train", "evaluate", "plot"]


def test_top_level_help_lists_every_command_in_whole_sentences(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    assert "train RL followers and evaluate policies on held-out episodes." in text
    for command in COMMANDS:
        assert f"\n  {command} " in text
    assert "SUPPRESS" not in text


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_a_description_and_shows_its_defaults(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert text.split("\n\n")[1].strip()  # a description paragraph after the usage
    assert "--debug" in text
    if command not in ("scenarios", "baselines"):
        assert "(default:" in text


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["evaluate", "--scenarios", "nope"], "unknown scenario 'nope'; valid presets"),
        (["evaluate", "--policies", "lpsi_nope"], "unknown baseline 'lpsi_nope'; available"),
        (["evaluate", "--policies", "runs/none.zip"], "no saved model at runs/none.zip"),
        (["evaluate", "--policies", "kanayama"], "'kanayama' drives the leader, not the followers"),
        (["evaluate", "--policies", "lpsi_slip", "--scenarios", "paper_a_case1"],
         "'lpsi_slip' cannot drive the 'kinematic' plant of scenario 'paper_a_case1'"),
        (["render", "paper_b_mu07", "--policy", "lpsi_io", "--out", "x.avi"],
         "unknown video suffix '.avi'"),
        (["plot", "no_such_run"], "no_such_run has no evaluations.json"),
    ],
)  # fmt: skip
def test_user_errors_are_one_line_and_exit_non_zero(argv, expected, capsys):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"formation {argv[0]}: error: ") and expected in err
    with pytest.raises((ValueError, OSError)):
        main([*argv, "--debug"])


def test_a_misspelled_flag_is_named_in_the_commands_usage_with_a_suggestion(capsys):
    with pytest.raises(SystemExit) as done:
        main(["evaluate", "--polices", "lpsi_io"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert "usage: formation evaluate" in err
    assert "unrecognized arguments: --polices lpsi_io (did you mean --policies?)" in err
    with pytest.raises(SystemExit):
        main(["render", "paper_b_mu07", "--polcy", "lpsi_io", "--out", "x.gif"])
    err = capsys.readouterr().err
    assert "--polcy" in err and "did you mean --policy?" in err and "required" not in err
    with pytest.raises(SystemExit):
        main(["render", "paper_b_mu07", "--out", "x.gif"])
    assert "the following arguments are required: --policy" in capsys.readouterr().err


def test_render_says_which_leader_runs_and_pairs_paper_bs_laws(tmp_path, capsys):
    video = tmp_path / "b4.gif"
    common = ["--out", str(video), "--seconds", "0.05", "--width", "64", "--height", "64"]
    assert main(["render", "paper_b_mu03", "--policy", "lpsi_slip", *common]) == 0
    out = capsys.readouterr().out
    assert "leader: leader_io (scenario paper_b_mu03's leader_policy" in out
    assert "--leader paired" in out
    assert main(["render", "paper_b_mu03", "--policy", "lpsi_slip", "--leader", "paired",
                 *common]) == 0  # fmt: skip
    assert "leader: leader_slip (the leader paired with lpsi_slip" in capsys.readouterr().out


def test_plot_draws_the_learning_curve_of_a_run(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    history = [{"timesteps": t, "procrustes_mean": 1.0 / t, "broken": 0.0} for t in (10, 20)]
    (run / "evaluations.json").write_text(json.dumps(history))
    assert main(["plot", str(run), "--baseline", "lpsi_io=0.2"]) == 0
    assert (run / "learning_curve.png").stat().st_size > 1000
    assert main(["plot", str(run), "--baseline", "lpsi_io"]) == 1
    assert "NAME=VALUE" in capsys.readouterr().err


def test_a_librarys_own_error_is_not_hidden_as_a_user_error(monkeypatch):
    import numpy as np

    import train.cli

    def broken(args):
        raise np.linalg.LinAlgError("Singular matrix")  # a ValueError subclass: a bug, not input

    monkeypatch.setattr(train.cli, "_plot", broken)
    with pytest.raises(np.linalg.LinAlgError):
        main(["plot", "somewhere"])


def test_evaluate_under_sensor_noise_and_delay(tmp_path, capsys):
    runs = {}
    for level in ("none", "high"):
        out = tmp_path / level
        argv = ["evaluate", "--policies", "lpsi_slip,lpsi_kinematic", "--episodes", "4",
                "--scenarios", "held_out", "--sensor-noise", level, "--out", str(out)]  # fmt: skip
        if level == "high":
            argv += ["--actuation-delay", "2"]
        assert main(argv) == 0
        runs[level] = json.loads((out / "results.json").read_text())
    capsys.readouterr()
    quiet, noisy = (runs[k]["summary"]["lpsi_slip"]["all"]["procrustes_mean"]["mean"]
                    for k in ("none", "high"))  # fmt: skip
    assert noisy != quiet  # every policy met the noise and the delay


def test_the_console_script_ends_evaluate_at_once_with_its_output_complete(tmp_path):
    """`formation evaluate` skips the interpreter's teardown (train.command.entry): its
    piped stdout still arrives whole, its files are written, its exit code is main's; another
    command ends the normal way (its atexit handlers run)."""
    import os
    import subprocess
    import sys

    script = ("import atexit, sys\nfrom train.command import entry\n"
              "atexit.register(lambda: print('teardown', file=sys.stderr))\n"
              "sys.argv = ['formation', *sys.argv[1:]]\nentry()\n")  # fmt: skip
    out = tmp_path / "eval"
    # buffered stdout (PYTHONUNBUFFERED would hide a missing flush); two baselines in two
    # worker processes, joined before the exit
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    run = subprocess.run(
        [sys.executable, "-c", script, "evaluate", "--policies", "lpsi_kinematic,smc",
         "--episodes", "2", "--scenarios", "held_out", "--jobs", "2", "--out", str(out)],
        capture_output=True, text=True, cwd=tmp_path, env=env,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert run.stdout.rstrip().endswith("distortion_vs_time.png, metric_vs_mu.png")
    assert json.loads((out / "results.json").read_text())["episodes"] == 2
    assert "teardown" not in run.stderr
    failed = subprocess.run([sys.executable, "-c", script, "evaluate", "--episodes", "0"],
                            capture_output=True, text=True, cwd=tmp_path, env=env)  # fmt: skip
    assert failed.returncode == 1 and "teardown" not in failed.stderr
    listed = subprocess.run([sys.executable, "-c", script, "scenarios"], capture_output=True,
                            text=True, cwd=tmp_path, env=env)  # fmt: skip
    no_stdout = script.replace("entry()", "sys.stdout = None\nentry()")  # as under `>&-`
    closed = subprocess.run(
        [sys.executable, "-c", no_stdout, "evaluate", "--policies", "lpsi_kinematic",
         "--episodes", "2", "--scenarios", "held_out", "--out", str(tmp_path / "closed")],
        capture_output=True, text=True, cwd=tmp_path, env=env,
    )  # fmt: skip
    assert closed.returncode == 0, closed.stderr  # the normal exit instead of a failed flush
    assert (tmp_path / "closed" / "results.json").exists() and "teardown" in closed.stderr
    assert listed.returncode == 0 and "held_out" in listed.stdout
    assert "teardown" in listed.stderr
