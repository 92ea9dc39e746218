"""The ``regen-mj`` command line: output contracts of run, compare, rig, analytic, bench, and the
handling of bad input (exit status 2, one line on stderr naming the value and the accepted range,
no traceback, nothing on stdout, nothing written).

Most tests call `regen_mj.cli.main` in-process; the bad-input tests and a few smoke tests run the
real console script in a subprocess, because exit status, stream separation and the absence of a
traceback are properties of the installed entry point, not of `main`.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from regen_mj.cli import main

SHORT = ["--duration", "6", "--warmup", "1"]
METRIC_KEYS = (
    "sma_rms", "dtl_rms", "sws_rms", "sws_peak", "power_dissipated_mean", "power_load_mean",
    "power_load_rms", "power_load_peak", "force_mr_rms", "force_em_rms",
)
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _script() -> list[str]:
    """The installed console script next to this interpreter, else ``python -m regen_mj.cli``."""
    exe = Path(sys.executable).with_name("regen-mj")
    return [str(exe)] if exe.is_file() else [sys.executable, "-P", "-m", "regen_mj.cli"]


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([*_script(), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=120, env=env)


def call_json(capsys, *args: str):
    """main(args) in-process; asserts status 0 and empty stderr; returns json.loads(stdout)."""
    capsys.readouterr()
    status = main(list(args))
    out, err = capsys.readouterr()
    assert status == 0, err
    assert err == ""
    return json.loads(out)  # raises unless stdout is exactly one JSON document


def call_text(capsys, *args: str) -> str:
    capsys.readouterr()
    status = main(list(args))
    out, err = capsys.readouterr()
    assert status == 0, err
    assert err == ""
    return out


def _finite_float(value) -> bool:
    return isinstance(value, float) and math.isfinite(value)


# -- run ------------------------------------------------------------------------------------------
def test_run_passive_json_has_metrics_and_configuration(capsys):
    """Catches a run --json that prints more or less than one JSON object, drops or renames a
    metric, emits a non-finite/non-float metric, omits the configuration that ran (speed,
    duration, dt, seed, warmup, road class, controller, vehicle), or that lets the passive damper
    report regenerated power (it has no generator)."""
    out = call_json(capsys, "run", *SHORT, "--seed", "3", "--speed", "15", "--dt", "0.0008",
                    "--json")
    assert isinstance(out, dict)
    for key in METRIC_KEYS:
        assert _finite_float(out[key]), (key, out.get(key))
    for key in ("sma_rms", "dtl_rms", "sws_rms", "sws_peak", "power_dissipated_mean"):
        assert out[key] > 0, key
    assert out["sws_peak"] >= out["sws_rms"]
    for key in ("power_load_mean", "power_load_rms", "power_load_peak", "force_mr_rms",
                "force_em_rms"):
        assert out[key] == 0.0, key
    config = out["config"]
    assert config["speed"] == 15.0
    assert config["duration"] == 6.0
    assert config["dt"] == 0.0008
    assert config["seed"] == 3
    assert config["warmup"] == 1.0
    assert config["road"]["road_class"] == "C"
    assert out["controller"]["controller"] == "passive"
    assert out["controller"]["damping"] == 1500.0
    assert out["vehicle"]["car"]["sprung_mass"] == 360.0
    assert out["vehicle"]["elemrd"]["load_resistance"] == 11.5  # default: matched load


def test_run_elemrd_json_regenerates_power(capsys):
    """Catches a constant-current run that does not drive the ELEMRD: zero regen power, zero MR
    force F_a, a controller record without the current, or inconsistent power statistics
    (peak < RMS < mean ordering broken)."""
    out = call_json(capsys, "run", *SHORT, "--controller", "constant-current", "--current", "1.0",
                    "--json")
    for key in METRIC_KEYS:
        assert _finite_float(out[key]), (key, out.get(key))
    assert out["power_load_mean"] > 0
    assert out["power_load_peak"] >= out["power_load_rms"] >= out["power_load_mean"] > 0
    assert out["force_mr_rms"] > 0
    assert out["force_em_rms"] > 0
    assert out["controller"] == {"controller": "constant-current", "current": 1.0}
    assert out["config"]["road"]["road_class"] == "C"


def test_run_without_json_prints_readable_table(capsys):
    """Catches the plain-text output regressing to JSON, a crash in the table formatter, or rows
    missing their labels and units."""
    text = call_text(capsys, "run", *SHORT, "--controller", "constant-current", "--current", "0.5")
    assert not text.lstrip().startswith("{")
    assert "class C road" in text
    for label in ("SMA RMS [m/s^2]", "DTL RMS [N]", "SWS RMS [m]", "generated power (e i, total electrical), mean [W]", "power into the load (i^2 Ra), mean [W]",
                  "MR adjustable force Fa, RMS [N]"):
        assert label in text, label
    assert "constant-current" in text


def test_run_same_seed_identical_different_seed_differs(capsys):
    """Catches hidden nondeterminism (unseeded RNG, state kept between runs) and a --seed that is
    ignored (every seed giving the same road)."""
    args = ["run", *SHORT, "--controller", "constant-current", "--current", "0.5", "--json"]
    capsys.readouterr()
    assert main([*args, "--seed", "7"]) == 0
    first = capsys.readouterr().out
    assert main([*args, "--seed", "7"]) == 0
    second = capsys.readouterr().out
    assert first == second
    other = call_json(capsys, *args, "--seed", "8")
    same = json.loads(first)
    assert other["config"]["seed"] == 8
    for key in ("sma_rms", "dtl_rms", "sws_rms", "power_load_mean"):
        assert other[key] != same[key], key


# -- analytic -------------------------------------------------------------------------------------
def test_analytic_json_with_modes(capsys):
    """Catches analytic --json losing a stationary statistic, or --modes not giving the two
    natural frequencies (body ~1 Hz, wheel hop ~12 Hz) in ascending order."""
    out = call_json(capsys, "analytic", "--road-class", "C", "--speed", "20", "--damping", "1500",
                    "--modes", "--json")
    for key in ("sma_rms", "dtl_rms", "sws_rms", "power_dissipated_mean"):
        assert _finite_float(out[key]) and out[key] > 0, key
    modes = out["modes_hz"]
    assert isinstance(modes, list) and len(modes) == 2
    assert all(_finite_float(m) for m in modes)
    assert 0 < modes[0] < modes[1]
    assert 0.5 < modes[0] < 3.0 and 5.0 < modes[1] < 30.0
    without = call_json(capsys, "analytic", "--json")
    assert "modes_hz" not in without
    assert without["sma_rms"] == out["sma_rms"]


# -- rig ------------------------------------------------------------------------------------------
def test_rig_json_several_currents(capsys):
    """Catches rig --json with several currents not printing one object per current in order,
    missing force_peak/emf_rms/power_noload, or an MR force that does not grow with current."""
    out = call_json(capsys, "rig", "--current", "0", "0.5", "1", "1.5", "--frequency", "8.3",
                    "--amplitude", "0.01", "--load", "open", "--json")
    assert isinstance(out, list) and len(out) == 4
    assert [d["current"] for d in out] == [0.0, 0.5, 1.0, 1.5]
    for d in out:
        for key in ("force_peak", "emf_rms", "power_noload"):
            assert _finite_float(d[key]) and d[key] > 0, key
        assert d["load_resistance"] == "open"
        assert d["power_load_mean"] == 0.0  # open circuit: no current in the load
    peaks = [d["force_peak"] for d in out]
    assert peaks == sorted(peaks) and peaks[0] < peaks[-1]


def test_rig_single_current_prints_one_object(capsys):
    """Catches a single-current rig --json printing a one-element list instead of an object."""
    out = call_json(capsys, "rig", "--current", "1", "--frequency", "8.3", "--amplitude", "0.01",
                    "--json")
    assert isinstance(out, dict)
    assert out["current"] == 1.0
    for key in ("force_peak", "emf_rms", "power_noload"):
        assert _finite_float(out[key]) and out[key] > 0, key


def test_rig_plot_writes_png(capsys, tmp_path):
    """Catches --plot writing nothing, an empty file, or a file that is not a PNG."""
    path = tmp_path / "loops.png"
    call_text(capsys, "rig", "--current", "0", "1.5", "--frequency", "8.3", "--amplitude", "0.01",
              "--plot", str(path))
    data = path.read_bytes()
    assert len(data) > 1000
    assert data.startswith(PNG_MAGIC)


# -- compare --------------------------------------------------------------------------------------
def test_compare_json_columns(capsys):
    """Catches compare --json missing the exact (Lyapunov) passive column, the simulated passive
    column or one of the ELEMRD current columns, or giving them other names; and the simulated
    passive column disagreeing with a plain passive run on the same seed."""
    out = call_json(capsys, "compare", *SHORT, "--json")
    assert list(out) == ["exact passive", "passive 1500", "ELEMRD 0 A", "ELEMRD 0.5 A",
                         "ELEMRD 1 A", "ELEMRD 1.5 A"]
    assert set(out["exact passive"]) == {"sma_rms", "dtl_rms", "sws_rms", "power_dissipated_mean"}
    for name, column in out.items():
        for key in ("sma_rms", "dtl_rms", "sws_rms", "power_dissipated_mean"):
            assert _finite_float(column[key]) and column[key] > 0, (name, key)
    assert out["passive 1500"]["power_load_mean"] == 0.0
    for current in ("0.5", "1", "1.5"):
        assert out[f"ELEMRD {current} A"]["power_load_mean"] > 0
    run = call_json(capsys, "run", *SHORT, "--json")
    assert run["sma_rms"] == out["passive 1500"]["sma_rms"]


# -- bench ----------------------------------------------------------------------------------------
def test_bench_json(capsys):
    """Catches bench --json missing a throughput figure or a ratio of issue 11 (the closed-loop
    batch of each law at each size, the single run, the task step), or reporting non-positive or
    non-finite values. (No speed threshold: speed is measured by the benchmark itself.)"""
    out = call_json(capsys, "bench", "--nsim", "8", "--duration", "0.2", "--repeats", "1", "--json",
                    "--engine", "python", "--controller", "constant-current")
    (batch,) = out["batch"]
    for key in ("batch_steps_per_second", "rollout_steps_per_second", "ratio"):
        assert _finite_float(batch[key]) and batch[key] > 0, key
    assert batch["nsim"] == 8
    assert math.isclose(batch["ratio"], batch["rollout_steps_per_second"] / batch["batch_steps_per_second"])
    out = call_json(capsys, "bench", "--nsim", "8", "4", "--duration", "0.2", "--repeats", "1", "--json",
                    "--controller", "skyhook", "--single-duration", "0.2", "--task-steps", "5")  # native
    assert [(b["controller"], b["nsim"]) for b in out["batch"]] == [("skyhook", 8), ("skyhook", 4)]
    for b in out["batch"]:
        for key in ("native_steps_per_second", "rollout_steps_per_second", "ratio", "ratio_native_model",
                    "ratio_cpu", "ratio_native_model_cpu", "ratio_native_model_unrecorded",
                    "ratio_native_model_unrecorded_cpu"):
            assert _finite_float(b[key]) and b[key] > 0, key
        assert len(b["load_average"]) == 3
        assert math.isclose(b["ratio"], b["rollout_steps_per_second"] / b["native_steps_per_second"])
    assert out["single"]["controller"] == "lqr-paper"
    for key in ("native_run_per_step_s", "raw_mj_step_python_s", "ratio_python", "ratio_python_cpu"):
        assert _finite_float(out["single"][key]) and out["single"][key] > 0, key
    for name, domain in (("task", "quarter_car"), ("task_full_car", "full_car")):  # both task domains
        task = out[name]
        assert task["domain"] == domain and task["sub_steps"] == 10 and task["agent_steps"] == 5
        for key in ("task_step_s", "null_task_step_s", "raw_steps_s", "ratio", "ratio_cpu", "ratio_python"):
            assert _finite_float(task[key]) and task[key] > 0, key
        assert math.isclose(task["ratio"], task["task_step_s"] / task["null_task_step_s"])
    assert len(out["load_average_before"]) == 3


# -- vehicle files --------------------------------------------------------------------------------
def test_vehicle_file_is_applied(capsys, tmp_path):
    """Catches a --vehicle file that is read but not used, and the --load default (matched)
    silently overriding the file's load_resistance: with an open circuit the ELEMRD regenerates
    no power and has no electromagnetic force."""
    path = tmp_path / "light.toml"
    path.write_text('[car]\nsprung_mass = 300.0\n[elemrd]\nload_resistance = "open"\n')
    args = ["run", *SHORT, "--controller", "constant-current", "--current", "1.0", "--json"]
    base = call_json(capsys, *args)
    out = call_json(capsys, *args, "--vehicle", str(path))
    assert out["vehicle"]["car"]["sprung_mass"] == 300.0
    assert out["vehicle"]["elemrd"]["load_resistance"] == "inf"
    assert out["power_load_mean"] == 0.0
    assert out["power_load_peak"] == 0.0
    assert out["force_em_rms"] == 0.0
    assert out["force_mr_rms"] > 0
    assert out["sma_rms"] != base["sma_rms"]
    # An explicit --load still wins over the file.
    matched = call_json(capsys, *args, "--vehicle", str(path), "--load", "matched")
    assert matched["vehicle"]["elemrd"]["load_resistance"] == 11.5
    assert matched["power_load_mean"] > 0


def test_rig_vehicle_file_load_is_applied(capsys, tmp_path):
    """Catches the rig's --load default (open) silently overriding a vehicle file's load."""
    path = tmp_path / "r20.toml"
    path.write_text("[elemrd]\nload_resistance = 20.0\n")
    args = ["rig", "--current", "1", "--frequency", "8.3", "--amplitude", "0.01", "--json"]
    out = call_json(capsys, *args, "--vehicle", str(path))
    assert out["load_resistance"] == 20.0
    assert out["power_load_mean"] > 0
    assert call_json(capsys, *args)["load_resistance"] == "open"


# -- the real console script ----------------------------------------------------------------------
def test_console_script_success(tmp_path):
    """Catches a broken entry point (not installed, wrong target, nonzero status on success) and
    anything printed to stderr on a good run."""
    proc = cli("run", *SHORT, "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert json.loads(proc.stdout)["controller"]["controller"] == "passive"
    proc = cli("analytic", "--modes", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "modes_hz" in proc.stdout and "Traceback" not in proc.stderr


BAD_TOML = {
    "invalid.toml": "[car\nsprung_mass = 300\n",
    "unknown.toml": "[car]\nsprung_mas = 300.0\n",
    "negative.toml": "[car]\nsprung_mass = -1\n",
    "table.toml": "[wheels]\nradius = 0.3\n",
    "dead-mr.toml": 'base = "paper"\n[elemrd]\nviscous_damping = 4000\n',
    # degenerate cars (issue 22): a weight that overflows, a tire and a body the theory cannot solve
    "heavy.toml": "[car]\nsprung_mass = 1e308\n",
    "stiff.toml": "[car]\ntire_stiffness = 1e12\n",
    "light.toml": "[car]\nsprung_mass = 1e-9\n",
    "q1-huge.toml": 'controller = "lqr"\n[parameters]\nq1 = 1e308\n',
}
RIG = ["rig", "--frequency", "8.3", "--amplitude", "0.01"]
PLOT = ["--plot", "loops.png"]  # relative to the case's own working directory

# id: (argv, value that must appear in the message, fragment stating what is accepted)
BAD_INPUT = {
    "road-class": (["run", *SHORT, "--road-class", "Z"], "Z", "accepted are A, B, C"),
    "analytic-road-class": (["analytic", "--road-class", "Z"], "Z", "accepted are A, B, C"),
    "speed-zero": (["run", *SHORT, "--speed", "0"], "0", "accepted range"),
    "speed-negative": (["run", *SHORT, "--speed", "-3"], "-3", "accepted range"),
    "speed-nan": (["run", *SHORT, "--speed", "nan"], "nan", "accepted range"),
    # the road's margin past the end at a crawl: 1e10 samples, which used to fill the memory
    "speed-tiny": (["run", "--duration", "0.01", "--warmup", "0", "--speed", "1e-6"], "speed 1e-06",
                   "accepted is at most"),
    "speed-tiny-native": (["run", "--duration", "0.01", "--warmup", "0", "--speed", "1e-6", "--controller",
                           "skyhook"], "speed 1e-06", "accepted is at most"),
    # C0 so large that the bench's forces leave no MR yield force (the plugin could not invert C1)
    "viscous-damping-dead-mr": (["run", *SHORT, "--controller", "skyhook", "--vehicle", "dead-mr.toml"],
                                "viscous_damping = 4000", "accepted range is 0 <= viscous_damping <"),
    "analytic-speed": (["analytic", "--speed", "-3"], "-3", "accepted range"),
    "duration-zero": (["run", "--duration", "0"], "0", "accepted range"),
    "duration-negative": (["run", "--duration", "-6"], "-6", "accepted range"),
    "damping-negative": (["run", *SHORT, "--damping", "-5"], "-5", "accepted range"),
    "analytic-damping": (["analytic", "--damping", "-5"], "-5", "accepted range"),
    "seed-negative": (["run", *SHORT, "--seed", "-1"], "-1", "accepted range"),
    "current-run": (["run", *SHORT, "--controller", "constant-current", "--current", "2"], "2",
                    "accepted range is 0 to 1.5 A"),
    "current-compare": (["compare", *SHORT, "--currents", "0", "2"], "2",
                        "accepted range is 0 to 1.5 A"),
    "current-rig": ([*RIG, "--current", "2"], "2", "accepted range is 0 to 1.5 A"),
    "dt-too-large": (["run", *SHORT, "--dt", "0.01"], "0.01", "accepted range is 0 < dt <="),
    "vehicle-missing": (["run", *SHORT, "--vehicle", "nope.toml"], "nope.toml", "does not exist"),
    "vehicle-invalid-toml": (["run", *SHORT, "--vehicle", "invalid.toml"], "invalid.toml",
                             "not valid TOML"),
    "vehicle-unknown-key": (["run", *SHORT, "--vehicle", "unknown.toml"], "sprung_mas",
                            "accepted keys are"),
    "vehicle-unknown-table": (["run", *SHORT, "--vehicle", "table.toml"], "wheels", "accepted are"),
    "vehicle-negative-mass": (["run", *SHORT, "--vehicle", "negative.toml"], "-1",
                              "accepted range"),
    "analytic-vehicle": (["analytic", "--vehicle", "negative.toml"], "-1", "accepted range"),
    "rig-vehicle": ([*RIG, "--current", "1", "--vehicle", "invalid.toml"], "invalid.toml",
                    "not valid TOML"),
    "controller": (["run", *SHORT, "--controller", "skyhook-nonexistent"], "skyhook-nonexistent",
                   "available are: add, constant-current"),
    "warmup-equal": (["run", "--duration", "6", "--warmup", "6"], "6", "accepted range"),
    "warmup-above": (["run", "--duration", "6", "--warmup", "10"], "10", "accepted range"),
    "load-word": (["run", *SHORT, "--load", "bogus"], "bogus", "accepted are open, matched"),
    "load-zero": (["run", *SHORT, "--load", "0"], "0", "accepted are open, matched"),
    "load-negative": (["compare", *SHORT, "--load", "-3"], "-3", "accepted are open, matched"),
    "rig-load": ([*RIG, "--current", "1", "--load", "bogus"], "bogus", "accepted are open, matched"),
    "bench-nsim": (["bench", "--nsim", "0"], "nsim", "accepted ranges"),
    "subcommand": (["frobnicate"], "frobnicate", "choose from"),
    # options that do not apply are refused, not ignored
    "current-not-constant": (["run", *SHORT, "--controller", "lqr", "--current", "1"], "--current",
                             "applies to --controller constant-current"),
    "scenario-quarter-car": (["run", *SHORT, "--scenario", "roll-bump"], "--scenario",
                             "accepted with --model full_car only"),
    "coherence-quarter-car": (["run", *SHORT, "--track-coherence", "none"], "--track-coherence",
                              "accepted with --model full_car only"),
    # rig with --plot: bad input must leave no plot behind
    "plot-current": ([*RIG, "--current", "2", *PLOT], "2", "accepted range is 0 to 1.5 A"),
    "plot-current-among-several": ([*RIG, "--current", "0", "1", "2", *PLOT], "2",
                                   "accepted range is 0 to 1.5 A"),
    "plot-load": ([*RIG, "--current", "1", "--load", "bogus", *PLOT], "bogus",
                  "accepted are open, matched"),
    "plot-vehicle": ([*RIG, "--current", "1", "--vehicle", "nope.toml", *PLOT], "nope.toml",
                     "does not exist"),
    "plot-type": ([*RIG, "--current", "1", "--plot", "loops.txt"], "loops.txt",
                  "accepted file types"),
    # degenerate cars: analytic refuses what run refuses, with one line and no numpy/scipy warning
    # before it (issue 22: analytic printed numbers after scipy's RuntimeWarning, exit 0, or a
    # math-domain traceback)
    "analytic-heavy-car": (["analytic", "--vehicle", "heavy.toml"], "static tire load is inf N",
                           "accepted is a car whose static tire loads"),
    "run-heavy-car": (["run", *SHORT, "--vehicle", "heavy.toml"], "static tire load is inf N",
                      "accepted is a car whose static tire loads"),
    "rig-heavy-car": ([*RIG, "--current", "1", "--vehicle", "heavy.toml"], "static tire load is inf N",
                      "accepted is a car"),
    "analytic-stiff-tire": (["analytic", "--vehicle", "stiff.toml"], "tire_stiffness 1e+12 N/m",
                            "accepted is a car whose stationary solution is finite"),
    "analytic-light-body": (["analytic", "--vehicle", "light.toml"], "sprung_mass 1e-09 kg",
                            "accepted is a car whose stationary solution is finite"),
    "run-stiff-tire": (["run", *SHORT, "--vehicle", "stiff.toml"], "dt = 0.0005", "accepted range"),
    # LQR weights that overflow: one line, not numpy's overflow warnings first
    "lqr-q1-huge": (["run", *SHORT, "--controller", "lqr", "--q1", "1e308"], "q1=1e+308",
                    "accepted are finite weights > 0"),
    "lqr-q1-huge-file": (["run", *SHORT, "--weights", "q1-huge.toml"], "q1=1e+308",
                         "accepted are finite weights > 0"),
    "full-car-lqr-q1-huge": (["run", "--model", "full_car", *SHORT, "--controller", "full-car-lqr",
                              "--q1", "1e308"], "q1=1e+308", "accepted are finite weights > 0"),
}


@pytest.fixture(scope="module")
def bad_input_results(tmp_path_factory):
    """Runs every BAD_INPUT case through the console script, concurrently (each start imports
    numpy/scipy/mujoco, ~1 s), each in its own folder holding the BAD_TOML files. Returns
    {id: (CompletedProcess, folder listing before, folder listing after)}."""
    from concurrent.futures import ThreadPoolExecutor

    def one(case_id: str):
        folder = tmp_path_factory.mktemp(case_id)
        for name, text in BAD_TOML.items():
            (folder / name).write_text(text)
        before = sorted(p.name for p in folder.iterdir())
        proc = cli(*BAD_INPUT[case_id][0], cwd=folder)
        return case_id, (proc, before, sorted(p.name for p in folder.iterdir()))

    with ThreadPoolExecutor(max_workers=max(2, 2 * (os.cpu_count() or 1))) as pool:
        return dict(pool.map(one, BAD_INPUT))


@pytest.mark.parametrize("case_id", list(BAD_INPUT))
def test_bad_input_is_one_line_on_stderr(bad_input_results, case_id):
    """Catches bad input that crashes with a traceback, exits 0 or 1 instead of 2, prints a usage
    dump or several lines, writes to stdout, gives a message that does not name the offending
    value or say what is accepted, or writes a file (e.g. the --plot image) before failing."""
    _, value, accepted = BAD_INPUT[case_id]
    proc, before, after = bad_input_results[case_id]
    assert "Traceback" not in proc.stderr, proc.stderr
    assert "Warning" not in proc.stderr, proc.stderr  # numpy's or scipy's, before the error line
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("regen-mj")
    assert value in lines[0], lines[0]
    assert accepted in lines[0], lines[0]
    assert after == before  # nothing written


@pytest.mark.parametrize("content", [
    "car = 3\n",  # [car] not a table -> AttributeError in params._build
    "[elemrd.bench]\ndamping_current = ['a', 'b']\n",  # float('a') -> ValueError in params._build
    None,  # --vehicle names a directory -> IsADirectoryError in load_vehicle
], ids=["car-not-a-table", "non-numeric-list", "directory"])
def test_malformed_vehicle_file_edge_cases(tmp_path, capsys, content):
    """Catches malformed parameter files that escape ParameterError and crash the CLI with a
    traceback instead of exiting 2 with one line."""
    path = tmp_path / "vehicle.toml"
    if content is None:
        path.mkdir()
    else:
        path.write_text(content)
    assert main(["run", *SHORT, "--vehicle", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "vehicle.toml" in err


def test_passive_damping_comes_from_the_vehicle_file_unless_given(capsys, tmp_path):
    """Catches --damping's default overriding the vehicle file's passive_damping (the passive
    reference of run/compare must be the car's own unless the command line says otherwise)."""
    path = tmp_path / "car.toml"
    path.write_text("[car]\npassive_damping = 3000\n")
    for extra, expected in (([], 3000.0), (["--damping", "1000"], 1000.0)):
        assert main(["run", *SHORT, "--vehicle", str(path), *extra, "--json"]) == 0
        assert json.loads(capsys.readouterr().out)["controller"]["damping"] == expected
