"""What a newcomer sees of the command line: help texts, --version, --out and --quiet, a
clean progress bar on a terminal, the setting printed before anything runs, refusals that
name the option as typed and the way out.

Checked against argparse's own parser objects (every option and its help), pyproject.toml
(the version), the file system, a pseudo-terminal (what tqdm draws on a real terminal) and
the options a user types.
"""

import argparse
import fcntl
import os
import pty
import re
import struct
import subprocess
import sys
import termios
import tomllib
from pathlib import Path

import pytest

import adrc_mj
from adrc_mj import cli
from adrc_mj.io.cliformat import HelpFormatter

ROOT = Path(__file__).resolve().parents[1]
ADRC_MJ = str(Path(sys.executable).with_name("adrc-mj"))
#: a 2 s GP2 run with its events inside, 2 seeds: about a second
SHORT = ["compare", "--plant", "GP2", "--duration", "2", "--steps", "0:1", "--loads", "1:1",
         "--noise-start", "1.5", "--seeds", "2"]
#: words that give an option's unit or say it has none
UNIT = re.compile(r"\((s|rad/s|V|deg|dB|output unit[^)]*)\)|\bunits? of\b|rad|N m|V/s|"
                  r"factor|counts|ratio|number|seed|per second|fraction|probability|correlation|Hz")


def subparsers():
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return parser, sub.choices


def test_every_option_has_help_and_numbers_a_unit():
    parser, commands = subparsers()
    assert set(commands) >= {"compare", "tune", "replay", "paper", "sweep", "robustness",
                             "export"}
    for name, p in commands.items():
        assert p.description, f"{name} --help has no description"
        for action in p._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.option_strings or action.dest} has no help"
            if action.type is float:
                assert UNIT.search(action.help), f"{name} {action.option_strings}: no unit"
            shown = HelpFormatter(name)._get_help_string(action) % {"default": "D"}
            assert shown.count("default") <= 1, shown  # stated once at most


@pytest.mark.parametrize("command", [[], *([name] for name in subparsers()[1])])
def test_help_has_no_markup_and_no_empty_defaults(command, capsys):
    with pytest.raises(SystemExit) as stop:
        cli.main([*command, "--help"])
    assert stop.value.code == 0
    text = capsys.readouterr().out
    for bad in ("``", "%%", "(default: None)", "(default: False)", ":mod:", ":func:"):
        assert bad not in text, f"{bad!r} in adrc-mj {' '.join(command)} --help"


def test_version_is_the_package_metadata():
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert adrc_mj.__version__ == version
    out = subprocess.run([ADRC_MJ, "--version"], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"adrc-mj {version}"


def test_out_holds_the_four_files_and_a_single_flag_overrides(tmp_path, capsys):
    other = tmp_path / "elsewhere" / "m.json"
    other.parent.mkdir()
    assert cli.main([*SHORT, "--out", str(tmp_path / "o"), "--json", str(other)]) == 0
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == [
        "compare.csv", "compare.png", "compare.rrd"]
    assert other.is_file()
    captured = capsys.readouterr()
    assert captured.err == ""  # no terminal: no progress bar
    assert f"metrics:   {other}" in captured.out


def test_setting_and_margins_are_printed_before_the_runs(tmp_path, capsys, monkeypatch):
    from adrc_mj import batch

    seen = {}

    def first_run(*args, **kwargs):
        seen["out"] = capsys.readouterr().out
        raise KeyboardInterrupt

    monkeypatch.setattr(batch, "simulate_batch", first_run)
    argv = [*SHORT, "--omega-cl", "3", "--k-eso", "8", "--b0", "1", "--order", "2",
            "--out", str(tmp_path)]
    assert cli.main(argv) == 130
    out = seen["out"]
    assert "order 2, omega_cl = 3 rad/s, k_eso = 8, b0 = 1, ts = 0.001 s, seeds 0..1" in out
    assert "reference: steps to [1.0] at [0.0] s" in out
    assert "load:      steps of [1.0] units of u at the plant input at [1.0] s" in out
    assert "duration:  2 s" in out
    assert re.search(r"linear-model loop: gain margin [0-9.]+, phase margin [0-9.]+ deg, "
                     "stable", out)


def run_on_terminal(argv):
    """stderr of ``argv`` run with stderr on a 100-column pseudo-terminal."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    os.close(master)
    assert proc.wait() == 0
    return b"".join(chunks).decode()


def test_one_clean_progress_bar_on_a_terminal_none_with_quiet(tmp_path):
    text = run_on_terminal([ADRC_MJ, *SHORT, "--out", str(tmp_path)])
    frames = [f for f in text.replace("\r\n", "\r").split("\r") if f.strip()]
    assert frames, text
    for frame in frames:  # no ": :", no fractions of runs, no negative time left
        # the three ADRC structures run as one batch: one bar naming them
        assert re.fullmatch(r"oADRC-A, oADRC-B, eADRC \(2 seeds \+ twin\): +\d+%\|.*\| "
                            r"\d/9 runs \[\d\d:\d\d<(\d\d:\d\d|\?)\]", frame.rstrip()), frame
    assert re.search(r"100%\|.*\| 9/9 runs", frames[-1]), frames[-1]
    assert run_on_terminal([ADRC_MJ, *SHORT, "--out", str(tmp_path), "--quiet"]) == ""


@pytest.mark.parametrize("extra, expected", [
    (["--plant", "GP1"], "give --allow-unstable to simulate it anyway"),
    (["--steps", "0:1,30:0", "--duration", "5"],
     "--steps times must lie in [0, --duration = 5.0 s), got [0.0, 30.0]"),
    (["--loads", "30:1"], "--loads times must lie in [0, --duration = 20.0 s)"),
    (["--omega-cl", "-3"], "--omega-cl must be a finite number > 0, got -3.0"),
    (["--step-tau", "-1"], "--step-tau must be a finite number > 0"),
    (["--ref-derivatives", "5"], "(from --ref-derivatives: M is 0 .. the order)"),
    (["--plant", "two_mass", "--order", "4"],
     "give a full tuning (--omega-cl, --k-eso and --b0, with --order) to run one anyway, "
     "or leave --order out"),
])
def test_refusals_name_the_option_as_typed_and_the_way_out(tmp_path, capsys, extra,
                                                           expected):
    argv = ["compare", "--plant", "GP2", "--out", str(tmp_path / "o"), *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not (tmp_path / "o" / "compare.rrd").exists()


@pytest.mark.parametrize("argv", [["sweep", "s.toml", "--out", "d"], ["robustness", "--out", "d"],
                                  ["paper"], ["compare"]])
def test_quiet_is_accepted_wherever_there_is_progress(argv):
    parser = cli.build_parser()
    assert parser.parse_args([*argv, "--quiet"]).quiet is True
    assert parser.parse_args(argv).quiet is False
    if argv[0] in ("sweep", "robustness"):  # the older spelling still works
        assert parser.parse_args([*argv, "--no-progress"]).quiet is True


@pytest.mark.parametrize("argv, expected", [
    (["export", "--order", "0", "--b0", "1", "--omega-cl", "3", "--k-eso", "8"],
     "adrc-mj export: error: --order must be an integer in 1..10, got 0"),
    (["export", "--order", "2", "--b0", "1", "--omega-cl", "3", "--k-eso", "8",
      "--rate-limit", "-1"], "adrc-mj export: error: --rate-limit must be a number > 0"),
    (["tune", "--plant", "GP2", "--pm", "-5", "--ts", "1e-3"],
     "adrc-mj tune: error: --pm must be a finite number > 0, got -5.0"),
    (["robustness", "--draws", "0"],
     "adrc-mj robustness: error: --draws must be an integer in 1..10000000, got 0"),
])
def test_other_commands_name_the_option_as_typed(argv, expected, tmp_path, capsys):
    out = [] if argv[0] == "tune" else ["--out", str(tmp_path / "o")]  # tune writes nothing
    assert cli.main([*argv, *out]) == 2
    assert capsys.readouterr().err.startswith(expected)
    assert not (tmp_path / "o").exists()


def test_quick_means_the_reduced_run_on_paper_as_on_robustness():
    """``paper --quick`` is ``--grid reduced`` (robustness has ``--quick``; a newcomer types
    the same flag); both forms together are refused."""
    from adrc_mj import cli

    parser = cli.build_parser()
    assert parser.parse_args(["paper", "--quick"]).grid == "reduced"
    assert parser.parse_args(["paper"]).grid == "full"
    with pytest.raises(SystemExit):
        parser.parse_args(["paper", "--quick", "--grid", "reduced"])
