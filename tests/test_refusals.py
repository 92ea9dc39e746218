"""Issue 22 item 4: every command refuses what `run` refuses, with one line and nothing before it.

* a degenerate car (a 1e308 kg body: its weight overflows) is refused by every command that reads
  a vehicle, quarter car and full car, before any work (`regen_mj.stability.check_car`);
* an output whose folder does not exist is refused by every command with an output option, exit 4,
  before any work, and nothing of the missing chain is created (README "No silent overwrite");
* losing the Dask scheduler mid-sweep is the one exit-5 line, without Dask's logged tracebacks.

Each case runs ``python -P -m regen_mj.cli`` in a subprocess (stderr, exit status and the files
left are properties of the real command): stderr is exactly one line, with no "Traceback" and no
"Warning" (numpy's or scipy's, or Dask's log) before it.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from conftest import default_sigint

ENV = dict(os.environ, MPLBACKEND="Agg")
ENV.pop("PYTHONPATH", None)
CLI = [sys.executable, "-P", "-m", "regen_mj.cli"]
SHORT = ["--duration", "0.4", "--warmup", "0.1"]


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=ENV)


def one_line(proc: subprocess.CompletedProcess, status: int, *fragments: str) -> str:
    err = proc.stderr
    assert "Traceback" not in err, err
    assert "Warning" not in err, err
    assert proc.returncode == status, (proc.returncode, err)
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("regen-mj: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


def _concurrently(cases: dict, run) -> dict:
    with ThreadPoolExecutor(max_workers=max(2, os.cpu_count() or 1)) as pool:
        return dict(pool.map(lambda item: (item[0], run(*item)), cases.items()))


# -- degenerate cars ------------------------------------------------------------------------------
HEAVY = "[car]\nsprung_mass = 1e308\n"
HEAVY_BODY = "[body]\nmass = 1e308\n"
SPEC = '[options]\nduration = 0.4\nwarmup = 0.1\nvehicle = "heavy.toml"\n[grid]\nseed = [0]\n'
QUARTER = "the quarter car: its static tire load is inf N"
FULL = "the full car: its static tire load is inf, inf, inf, inf N"
# id: (argv, fragment); every command that takes --vehicle
DEGENERATE = {
    "run": (["run", *SHORT, "--vehicle", "heavy.toml"], QUARTER),
    "view": (["view", *SHORT, "--vehicle", "heavy.toml"], QUARTER),
    "compare": (["compare", *SHORT, "--vehicle", "heavy.toml"], QUARTER),
    "rig": (["rig", "--current", "1", "--frequency", "5", "--amplitude", "0.01", "--vehicle", "heavy.toml"],
            QUARTER),
    "analytic": (["analytic", "--vehicle", "heavy.toml"], QUARTER),
    "response": (["response", "--method", "exact", "--controller", "lqr", "--vehicle", "heavy.toml"], QUARTER),
    "tune": (["tune", "lqr", "--pop", "4", "--gens", "1", *SHORT, "--vehicle", "heavy.toml", "--out", "t"],
             QUARTER),
    "leaderboard": (["leaderboard", "--quick", "--vehicle", "heavy.toml", "--out", "lb"], QUARTER),
    "episode": (["episode", "--task", "quarter_car/ride", "--steps", "5", "--vehicle", "heavy.toml"], QUARTER),
    "sweep": (["sweep", "spec.toml", "--out", "sw"], QUARTER),
    "run-full-car": (["run", "--model", "full_car", *SHORT, "--vehicle", "body.toml"], FULL),
    "analytic-full-car": (["analytic", "--model", "full_car", "--vehicle", "body.toml"], FULL),
    "episode-full-car": (["episode", "--task", "full_car/ride", "--steps", "5", "--vehicle", "body.toml"], FULL),
}


@pytest.fixture(scope="module")
def degenerate_results(tmp_path_factory):
    folders = {case: tmp_path_factory.mktemp(case) for case in DEGENERATE}

    def one(case, entry):
        folder = folders[case]
        (folder / "heavy.toml").write_text(HEAVY)
        (folder / "body.toml").write_text(HEAVY_BODY)
        (folder / "spec.toml").write_text(SPEC)
        before = sorted(p.name for p in folder.iterdir())
        proc = cli(*entry[0], cwd=folder)
        return proc, before, sorted(p.name for p in folder.iterdir())

    return _concurrently(DEGENERATE, one)


@pytest.mark.parametrize("case", list(DEGENERATE))
def test_every_command_refuses_a_degenerate_car(degenerate_results, case):
    """Catches a command that reads a 1e308 kg car and prints numbers after scipy's RuntimeWarning
    with exit 0 (analytic), fails with the plugin's NaN-bias lines and a traceback (full-car run),
    a LinAlgError traceback (full-car analytic), or leaves a file: each is exit 2 with one line
    naming the quantity and what is accepted, nothing written."""
    proc, before, after = degenerate_results[case]
    one_line(proc, 2, DEGENERATE[case][1], "accepted is a car whose static tire loads")
    assert proc.stdout == ""
    assert after == before


# -- outputs in a folder that does not exist --------------------------------------------------------
MISSING = "no/such"  # under the case's folder: nothing of it may be created
# id: (argv with {out} for the output path, the output's file name or folder)
OUTPUTS = {
    "run-mcap": (["run", *SHORT, "--mcap", "{out}"], "r.mcap"),
    "run-html": (["run", *SHORT, "--html", "{out}"], "r.html"),
    "full-car-mcap": (["run", "--model", "full_car", *SHORT, "--mcap", "{out}"], "r.mcap"),
    "rig-plot": (["rig", "--current", "1", "--frequency", "5", "--amplitude", "0.01", "--plot", "{out}"], "r.png"),
    "response-plot": (["response", "--method", "exact", "--plot", "{out}"], "r.png"),
    "episode-html": (["episode", "--task", "quarter_car/ride", "--steps", "5", "--html", "{out}"], "e.html"),
    "generator-fem-out": (["generator", "fem", "--out", "{out}"], "g.toml"),
    "generator-fem-plot": (["generator", "fem", "--plot", "{out}"], "g.png"),
    "tune-out": (["tune", "lqr", "--pop", "4", "--gens", "1", *SHORT, "--out", "{out}"], "t"),
    "reproduce-out": (["reproduce", "--out", "{out}"], "results"),
    "leaderboard-out": (["leaderboard", "--quick", "--out", "{out}"], "lb"),
    "sweep-out": (["sweep", "spec.toml", "--out", "{out}"], "sw"),
    "generator-study-out": (["generator", "study", "--quick", "--seed", "0", "--out", "{out}"], "gs"),
}


@pytest.fixture(scope="module")
def output_results(tmp_path_factory):
    folders = {case: tmp_path_factory.mktemp(case) for case in OUTPUTS}

    def one(case, entry):
        folder = folders[case]
        (folder / "spec.toml").write_text(SPEC.replace('vehicle = "heavy.toml"\n', ""))
        argv = [a.replace("{out}", f"{MISSING}/{entry[1]}") for a in entry[0]]
        t0 = time.monotonic()
        proc = cli(*argv, cwd=folder)
        return proc, time.monotonic() - t0, folder

    return _concurrently(OUTPUTS, one)


@pytest.mark.parametrize("case", list(OUTPUTS))
def test_output_in_a_missing_folder_is_refused_before_any_work(output_results, case):
    """Catches an output whose folder does not exist being created with its whole chain
    (`reproduce --out /no/such/dir/results` made /no/such/dir and started a 30-minute study),
    refused only after the work, with another status than 4, or with more than one line: README
    "its folder must exist"."""
    if case.startswith("generator-study"):
        pytest.importorskip("skfem")
    proc, seconds, folder = output_results[case]
    name = OUTPUTS[case][1]
    one_line(proc, 4, f"{MISSING}/{name}", f"folder '{folder / MISSING}' does not exist")
    assert proc.stdout == ""
    assert not (folder / "no").exists()
    assert seconds < 60  # before the work (reproduce would take minutes, generator fem seconds)


# -- the Dask scheduler lost mid-sweep ----------------------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_lost_scheduler_is_one_line(tmp_path):
    """Catches Dask's client logging its cancelled reconnect (a 34-line traceback at ERROR) before
    the exit-5 line when the scheduler is killed mid-sweep: a scheduler and a worker are started as
    processes, the sweep runs against them, the scheduler is SIGKILLed after the first parts; the
    sweep ends with the one line, exit 5, and keeps its parts for a resume."""
    pytest.importorskip("distributed")
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    module = [sys.executable, "-P", "-m"]
    scheduler = subprocess.Popen([*module, "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], cwd=tmp_path, env=ENV,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=default_sigint)
    worker = subprocess.Popen([*module, "distributed.cli.dask_worker", address, "--nworkers", "1",
                               "--nthreads", "1", "--no-dashboard"], cwd=tmp_path, env=ENV,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=default_sigint)
    (tmp_path / "spec.toml").write_text('[sweep]\nchunk = 1\n[options]\nduration = 2.0\nwarmup = 0.1\n'
                                        'controller = "skyhook"\n[grid]\nseed = {start = 0, count = 40}\n')
    sweep = subprocess.Popen([*CLI, "sweep", "spec.toml", "--out", "out", "--dask", address], cwd=tmp_path,
                             env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             preexec_fn=default_sigint)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and sweep.poll() is None:
            if len(list((tmp_path / "out" / "parts").glob("*.parquet"))) >= 2:
                break
            time.sleep(0.05)
        assert sweep.poll() is None, sweep.communicate()
        scheduler.kill()
        out, err = sweep.communicate(timeout=120)
    finally:
        for proc in (sweep, scheduler, worker):
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=30)
    sweep.stderr = err
    one_line(sweep, 5, "--dask: the connection to the scheduler was lost", "the finished parts are kept")
    assert out == ""
    assert len(list((tmp_path / "out" / "parts").glob("*.parquet"))) >= 2


@pytest.mark.parametrize("name, lost", [
    ("CommClosedError", True), ("FutureCancelledError", True), ("CancelledError", True),
    ("StreamClosedError", True), ("KilledWorker", True), ("ZeroDivisionError", False),
])
def test_every_dask_loss_is_a_service_error(name, lost):
    """Catches one of Dask's reports of a lost scheduler or connection escaping as a traceback:
    each becomes the one-line ServiceError (exit 5); a task's own error is not taken for one."""
    from regen_mj.errors import ServiceError
    from regen_mj.sweep import lost_cluster

    error = type(name, (Exception,), {})("in <TCP ConnectionPool>:\n  ConnectionResetError")
    result = lost_cluster(error)
    if not lost:
        assert result is None
        return
    assert isinstance(result, ServiceError) and result.exit_status == 5
    assert "\n" not in str(result) and "run again to resume" in str(result)
    assert lost_cluster(OSError("Connection refused")) is not None
