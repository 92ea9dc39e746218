"""What a new user meets first (issue 16): shipped presets by name from any folder, progress on
stderr when it is not a terminal, help for every command and option, units in printed numbers,
names that do not exist listed with the ones that do, and a core install without the FEM stack.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from conftest import REPO
from regen_mj import presets
from regen_mj.cli import COMMANDS, REPORT_UNITS, build_parser, main
from regen_mj.errors import NotFoundError
from regen_mj.progress import Progress, quiet

PRESET_OPTIONS = {"--vehicle": "vehicle", "--weights": "weights", "--generator": "generator"}


def _script() -> list[str]:
    exe = Path(sys.executable).with_name("regen-mj")
    return [str(exe)] if exe.is_file() else [sys.executable, "-P", "-m", "regen_mj.cli"]


def _cli(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([*_script(), *args], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, MPLBACKEND="Agg", **env))


# -- presets --------------------------------------------------------------------------------------
def test_presets_command_lists_every_shipped_file(capsys):
    """Catches `regen-mj presets` leaving out a shipped file of any kind, a description missing,
    or a path that does not exist."""
    assert main(["presets", "--json"]) == 0
    table = json.loads(capsys.readouterr().out)
    assert set(table) == set(presets.KINDS)
    for kind, entries in table.items():
        assert sorted(entries) == presets.available(kind)
        for name, entry in entries.items():
            assert entry["description"] and Path(entry["path"]).is_file(), (kind, name)
    assert main(["presets"]) == 0
    text = capsys.readouterr().out
    for kind in presets.KINDS:
        for name in presets.available(kind):
            assert re.search(rf"^  {re.escape(name)}\s+\S", text, re.M), name


def _readme_preset_lines() -> list[str]:
    """README command lines (```sh blocks) that name a shipped preset."""
    text = (REPO / "README.md").read_text()
    lines = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        for line in block.splitlines():
            line = line.split("  #")[0].strip()
            if not line.startswith("regen-mj "):
                continue
            words = shlex.split(line)
            if any(w in PRESET_OPTIONS and presets.is_name(words[i + 1]) for i, w in enumerate(words[:-1])):
                lines.append(line)
    return lines


def test_readme_names_presets():
    """Catches the README going back to source-tree paths for shipped presets (they fail outside
    the repository) and the preset test below running nothing."""
    lines = _readme_preset_lines()
    assert any("--weights lqr-tuned" in line for line in lines)
    assert any("--vehicle paper" in line for line in lines)
    assert "controllers/presets/" not in "\n".join(t for t in (REPO / "README.md").read_text().splitlines()
                                                   if t.startswith("regen-mj "))


@pytest.mark.parametrize("line", _readme_preset_lines())
def test_readme_preset_lines_run_outside_the_repository(tmp_path, line):
    """Catches a README command that names a shipped preset but fails from a folder outside the
    repository (the presets must resolve from the installed package)."""
    done = _cli(shlex.split(line)[1:], cwd=tmp_path)
    assert done.returncode == 0, (line, done.stderr)


# -- progress -------------------------------------------------------------------------------------
class _Stream(io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self.tty = tty

    def isatty(self) -> bool:
        return self.tty


def test_progress_lines_off_a_terminal_bar_on_one_nothing_when_quiet():
    """Catches the helper printing nothing to a pipe, flooding it (more than one line a tenth of
    the work), talking about short work, drawing no bar on a terminal, or ignoring --quiet."""
    pipe = _Stream(False)
    with Progress("stage", 1000, unit="steps", stream=pipe, interval=0) as bar:
        for _ in range(1000):
            bar.update(1)
    lines = pipe.getvalue().splitlines()
    assert 10 <= len(lines) <= 11, lines
    assert re.fullmatch(r"regen-mj: stage: 100/1000 steps \(10 %\), \d+ s elapsed, about \d+ s left", lines[0])
    assert lines[-1].startswith("regen-mj: stage: 1000/1000 steps (100 %)")

    short = _Stream(False)
    with Progress("stage", 10, stream=short, interval=60) as bar:
        bar.update(10)
    assert short.getvalue() == ""

    tty = _Stream(True)
    with Progress("stage", 10, stream=tty) as bar:
        bar.update(10)
    assert "\r" in tty.getvalue() and "stage" in tty.getvalue()

    for stream in (_Stream(False), _Stream(True)):
        with quiet(), Progress("stage", 10, stream=stream, interval=0) as bar:
            bar.update(10)
        assert stream.getvalue() == ""


@pytest.mark.parametrize("args, stage", [
    (["tune", "passive", "--pop", "4", "--gens", "2", "--duration", "2", "--warmup", "0.5",
      "--out", "{tmp}/t", "--json"], r"tune passive .*: 1/2 gens \(50 %\)"),
    (["run", "--duration", "100", "--warmup", "1", "--json"], r"run: \d+/200000 steps"),
    (["bench", "--nsim", "4", "--duration", "0.1", "--repeats", "1", "--json"], r"bench .*: 1/3 timings"),
    (["generator", "fem", "--positions", "5", "--mesh", "coarse", "--turns", "100", "--json"],
     r"generator fem .*: 1/5 positions"),
])
def test_long_commands_report_progress_to_a_pipe_unless_quiet(tmp_path, args, stage):
    """Catches a long command that stays silent under tee/CI/nohup (stderr a pipe), prints its
    progress on stdout (it must stay one JSON object), or keeps talking with --quiet."""
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    done = _cli(args, cwd=tmp_path, REGEN_MJ_PROGRESS_INTERVAL="0")
    assert done.returncode == 0, done.stderr
    json.loads(done.stdout)
    assert re.search(rf"^regen-mj: {stage}", done.stderr, re.M), done.stderr
    assert re.search(r"elapsed", done.stderr)
    # A second output folder beside the first (replacing every "/t" also turned /tmp into /qmp,
    # a missing chain the command used to create silently and now refuses).
    args = [str(tmp_path / "q") if a == str(tmp_path / "t") else a for a in args]
    silent = _cli([*args, "--quiet"], cwd=tmp_path, REGEN_MJ_PROGRESS_INTERVAL="0")
    assert silent.returncode == 0 and silent.stderr == "", silent.stderr


# -- help -----------------------------------------------------------------------------------------
def _parsers(parser: argparse.ArgumentParser, prefix: str = "regen-mj"):
    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _parsers(sub, f"{prefix} {name}")


def test_every_command_and_option_has_help():
    """Catches an option without help text (--road-generator, bench --repeats and --json had
    none), a command missing from the top-level help or shown without a description, and
    reStructuredText backticks in help output."""
    parser = build_parser()
    top = parser.format_help()
    for name in COMMANDS:
        assert re.search(rf"^    {name}\s*\n?\s+\S", top, re.M), name
    checked = 0
    for prog, sub in _parsers(parser):
        text = sub.format_help()
        assert "`" not in text, prog
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
                continue
            assert action.help and action.help.strip(), f"{prog} {'/'.join(action.option_strings) or action.dest}"
            checked += 1
    assert checked > 100


def test_full_car_lqr_is_listed_and_needs_the_full_car(capsys):
    """Catches run --help and the unknown-controller list omitting full-car-lqr, and choosing it
    on the quarter car giving a bare "unknown" instead of saying it needs --model full_car."""
    assert "full-car-lqr" in " ".join(build_parser()._subparsers._group_actions[0].choices["run"]
                                      .format_help().split())
    assert main(["run", "--controller", "full-car-lqr"]) == 2
    assert "needs the full car: add --model full_car" in capsys.readouterr().err
    assert main(["run", "--controller", "nope"]) == 2
    assert "full-car-lqr" in capsys.readouterr().err


@pytest.mark.parametrize("args", [["analytic", "--modes"], ["analytic", "--model", "full_car"]])
def test_analytic_prints_units(capsys, args):
    """Catches an analytic report key printed without its unit (every key needs one in
    REPORT_UNITS, nested ones too)."""
    assert main([*args, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    keys = set(report) | {k for v in report.values() if isinstance(v, dict) for k in v}
    assert keys <= set(REPORT_UNITS), keys - set(REPORT_UNITS)
    assert main(args) == 0
    for line in capsys.readouterr().out.splitlines():
        key = line.split()[0]
        assert line.rstrip().endswith(REPORT_UNITS[key]), line


# -- names that do not exist ----------------------------------------------------------------------
def test_missing_names_list_what_exists(tmp_path):
    """Catches a missing controller, task, scenario, preset or weights key raising a bare
    ParameterError (or a list that omits the names that do exist)."""
    from regen_mj import tasks
    from regen_mj.control import make_controller
    from regen_mj.controllers.weights import read_weights
    from regen_mj.full_car_rollout import make_tracks
    from regen_mj.full_car import FullCarParams
    from regen_mj.rollout import RunConfig

    cases = [
        (lambda: make_controller("nope"), "passive"),
        (lambda: tasks.load("quarter_car", "drift"), "ride"),
        (lambda: tasks.load("bicycle", "ride"), "full_car"),
        (lambda: make_tracks(RunConfig(duration=10.0), FullCarParams(), scenario="crater"), "roll-bump"),
        (lambda: presets.resolve("weights", "lqr-tund"), "lqr-tuned"),
    ]
    path = tmp_path / "w.toml"
    path.write_text('controller = "lqr"\nweight = 3\n[parameters]\nq1 = 1\n')
    cases.append((lambda: read_weights(path), "parameters"))
    for call, listed in cases:
        with pytest.raises(NotFoundError) as info:
            call()
        assert listed in info.value.available, (str(info.value), listed)
        assert "available are: " in str(info.value)


# -- the generator extra --------------------------------------------------------------------------
BLOCKED = ("skfem", "gmsh", "sklearn")
WITHOUT_FEM = textwrap.dedent("""
    import contextlib, io, sys
    class Block:
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in {blocked!r}:
                raise ModuleNotFoundError(f"No module named {{name!r}} (blocked)", name=name)
    sys.meta_path.insert(0, Block())
    import regen_mj
    from regen_mj.cli import main
    tmp = sys.argv[1]
    commands = [
        ["run", "--duration", "2", "--warmup", "0.5", "--json", "--mcap", tmp + "/r.mcap", "--html", tmp + "/r.html"],
        ["run", "--weights", "lqr-tuned", "--duration", "2", "--warmup", "0.5", "--json"],
        ["log", tmp + "/r.mcap", "--json"],
        ["compare", "--duration", "2", "--warmup", "0.5", "--json"],
        ["rig", "--current", "1", "--frequency", "5", "--amplitude", "0.01", "--json"],
        ["analytic", "--json"], ["analytic", "--model", "full_car", "--json"],
        ["bench", "--nsim", "2", "--duration", "0.05", "--repeats", "1", "--json"],
        ["tune", "passive", "--pop", "4", "--gens", "1", "--duration", "1", "--warmup", "0.2", "--out", tmp + "/t", "--json"],
        ["presets", "--json"],
    ]
    for args in commands:
        with contextlib.redirect_stdout(io.StringIO()):
            status = main(args + ["--quiet"])
        assert status == 0, args
    loaded = sorted(m for m in sys.modules if m.split(".")[0] in {blocked!r})
    assert not loaded, loaded
    print(main(["generator", "fem", "--json"]))
""").format(blocked=BLOCKED)


def test_core_commands_work_without_the_generator_extra(tmp_path):
    """Catches `import regen_mj` or any non-generator command importing scikit-fem, gmsh or
    scikit-learn (they are the optional `generator` extra), and `regen-mj generator` without them
    failing with a traceback instead of one line naming the extra (exit 2)."""
    done = subprocess.run([sys.executable, "-P", "-c", WITHOUT_FEM, str(tmp_path)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600, env=dict(os.environ, MPLBACKEND="Agg"))
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().splitlines()[-1] == "2"
    assert done.stderr.strip().splitlines()[-1] == (
        "regen-mj generator needs the generator extra: pip install 'regen-mj[generator]' "
        "(missing: skfem, gmsh)")
