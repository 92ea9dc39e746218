"""`regen-mj sweep` (regen_mj/sweep/) and ``--dask`` (regen_mj/distributed.py): a sweep row is
`run --json` bit for bit, an interrupted sweep resumes without loss or repeat, the Dask path
(sweep, tune, generator FEM) gives the local bits, a killed worker loses nothing, and bad specs,
addresses and mismatched workers are refused with one line.

One LocalCluster of 2 workers on 127.0.0.1 serves every Dask test (module fixture: Dask starts in
seconds); runs are 0.4-0.6 s of simulated time, so each test takes a few seconds.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from regen_mj import sweep as sweep_module
from regen_mj.cli import main
from regen_mj.distributed import VersionMismatch, check_workers, connect, parse_address
from regen_mj.errors import ParameterError
from regen_mj.sweep import argv_of, load_spec, run_options, sweep

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
GRID = """
[sweep]
chunk = 3
heatmap = ["speed", "road-class"]

[options]
duration = 0.5
warmup = 0.1
controller = "skyhook"

[grid]
speed = [10.0, 25.0]
road-class = ["B", "D"]
seed = {start = 3, count = 3}
"""


def _spec(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _table(folder: Path):
    return pq.read_table(folder / "results.parquet")


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 workers started by `connect("local:2")` (the --dask local:N path);
    tests pass its scheduler's tcp:// address, the path of a remote cluster."""
    with connect("local:2") as client:
        yield client


@pytest.fixture(scope="module")
def local_grid(tmp_path_factory):
    """The GRID sweep run here (no Dask): (spec path, output folder)."""
    root = tmp_path_factory.mktemp("grid")
    spec = _spec(root, GRID)
    sweep(spec, root / "local", progress=False)
    return spec, root / "local"


def _numbers(summary: dict) -> dict:
    return {k: v for k, v in summary.items() if v is None or (isinstance(v, (int, float)) and not isinstance(v, bool))}


def _same(a, b) -> bool:
    if a is None or b is None:
        return (a is None or (isinstance(a, float) and math.isnan(a))) and (b is None or (isinstance(b, float) and math.isnan(b)))
    return a == b


def test_every_row_is_run_json_bit_for_bit(tmp_path, capsys):
    """Catches a sweep that runs something other than `run` (another engine, a default not
    applied, a batch whose simulation i is not the single run of seed i, a metric dropped or
    rounded): every row of a sweep over both engines, a vehicle file, a shipped vehicle and the
    full car equals `regen-mj run --json` with the same options, number for number."""
    vehicle = tmp_path / "soft.toml"
    vehicle.write_text("[car]\nspring_stiffness = 16000.0\n")
    spec = _spec(tmp_path, f"""
[options]
duration = 0.4
warmup = 0.1
[grid]
seed = [0, 5]
[[runs]]
controller = "skyhook"
c-sky = 2500.0
[[runs]]
controller = "lqr-paper"
active = true
vehicle = "paper"
[[runs]]
controller = "passive"
vehicle = "{vehicle}"
[[runs]]
model = "full_car"
controller = "skyhook"
""")
    summary = sweep(spec, tmp_path / "out", progress=False)
    table = _table(tmp_path / "out").to_pylist()
    assert summary["runs"] == len(table) == 8
    assert {row["engine"] for row in table} == {"native", "python", "full_car"}
    options = run_options()
    for row, options_row in zip(table, load_spec(spec).rows):
        assert row["error"] is None
        capsys.readouterr()
        assert main(["run", "--json", *argv_of(options_row, options)]) == 0
        expected = _numbers(json.loads(capsys.readouterr().out))
        assert len(expected) > 15
        different = [k for k, v in expected.items() if not _same(v, row.get(k))]
        assert not different, (options_row, different[:5])


def test_summary_and_heatmap_follow_from_the_table(local_grid):
    """Catches a summary that is not the table's statistics (wrong cell grouping, a population
    instead of a sample standard deviation, seeds mixed into cells) and missing figures: the mean
    and standard error of one cell recomputed from results.parquet, one PNG per heatmap metric."""
    _, out = local_grid
    table = _table(out).to_pylist()
    assert len(table) == 12 and sorted(r["row"] for r in table) == list(range(12))
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["cells"]) == 4 and summary["resumed"] == 0 and summary["retried"] == []
    cell = next(c for c in summary["cells"] if c["speed"] == 25.0 and c["road_class"] == "D")
    values = np.array([r["sma_rms"] for r in table if r["speed"] == 25.0 and r["road_class"] == "D"])
    assert cell["runs"] == len(values) == 3
    assert cell["sma_rms_mean"] == pytest.approx(values.mean(), rel=1e-12)
    assert cell["sma_rms_se"] == pytest.approx(values.std(ddof=1) / math.sqrt(3), rel=1e-12)
    # Physics sanity: class D is 4x class B in amplitude, so the body acceleration is larger.
    b = next(c for c in summary["cells"] if c["speed"] == 25.0 and c["road_class"] == "B")
    assert cell["sma_rms_mean"] > 2.5 * b["sma_rms_mean"]
    for metric in sweep_module.DEFAULT_HEATMAP_METRICS:
        assert (out / f"heatmap_{metric}.png").read_bytes()[:8] == PNG_MAGIC
    csv_lines = (out / "summary.csv").read_text().splitlines()
    assert len(csv_lines) == 5 and "sma_rms_se" in csv_lines[0]


def test_interrupted_sweep_resumes_without_loss_or_repeat(local_grid, tmp_path, monkeypatch):
    """Catches a resume that loses runs, recomputes finished ones or writes a row twice: a
    sweep stopped by Ctrl-C after its second part (of four), then restarted, computes only the rest, and
    its table equals the uninterrupted one."""
    spec, reference = local_grid
    out = tmp_path / "again"

    def stop(done, total):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt, match="6 of 12 runs are kept"):
        sweep(spec, out, progress=False, on_part=stop)
    assert len(list((out / "parts").glob("*.parquet"))) == 2
    computed = []
    real = sweep_module.compute_task
    monkeypatch.setattr(sweep_module, "compute_task",
                        lambda items, nthread=1: computed.extend(r for i in items for r in i.rows) or real(items, nthread))
    summary = sweep(spec, out, progress=False)
    assert summary["computed_now"] == 6 and summary["resumed"] == 6
    assert len(computed) == 6 and len(set(computed)) == 6
    assert _table(out).equals(_table(reference))
    # A third start finds everything done and runs nothing.
    computed.clear()
    assert sweep(spec, out, progress=False)["computed_now"] == 0 and computed == []


def test_sigterm_then_kill_9_mid_sweep_then_resume(local_grid, tmp_path):
    """Catches an interruption that loses finished runs, leaves a half-written part that a
    resume trusts, or blocks the resume: the command stopped by SIGTERM after its first part
    (exit 143, saying what is kept), started again and killed with SIGKILL after another part,
    started a third time, ends with the uninterrupted table and no stray file."""
    spec, reference = local_grid
    out = tmp_path / "killed"
    command = [sys.executable, "-P", "-m", "regen_mj.cli", "sweep", str(spec), "--out", str(out), "--quiet"]

    def stop_after(parts: int, sig: int) -> tuple[int, bytes]:
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            deadline = time.monotonic() + 60
            while len(list((out / "parts").glob("*.parquet"))) < parts and process.poll() is None:
                assert time.monotonic() < deadline
                time.sleep(0.02)
            process.send_signal(sig)
            _, err = process.communicate()
        finally:
            process.kill()
            process.wait()
        return process.returncode, err

    status, err = stop_after(1, signal.SIGTERM)
    if status != 0:  # it may have finished before the signal on a fast machine
        assert status == 143 and b"runs are kept in" in err, err
    stop_after(len(list((out / "parts").glob("*.parquet"))) + 1, signal.SIGKILL)
    assert subprocess.run(command, capture_output=True).returncode == 0
    assert _table(out).equals(_table(reference))
    assert not [p for p in (out / "parts").iterdir() if not p.name.endswith(".parquet")]


@pytest.mark.parametrize("text, message", [
    ("[grid]\nsped = [1.0]\n", "'sped' is not a run option; accepted are: "),
    ("[grid]\nspeed = [10.0, -1.0]\n", "argument --speed: '-1.0': accepted range is a finite number > 0"),
    ("[options]\nroad-class = \"Z\"\n", "'Z'"),
    ("[options]\ncontroller = \"skyhook\"\ncurrent = 1.0\n", "--current applies to --controller constant-current"),
    ("[sweep]\nchunk = 0\n", "chunk = 0: accepted range is an integer from 1 to"),
    ("[sweep]\nheatmap = [\"speed\", \"dt\"]\n[grid]\nspeed = [1.0, 2.0]\n", "heatmap axis 'dt': accepted are"),
    ("[options]\nhtml = \"x.html\"\n", "'html' is not a run option"),
    ("[grid]\nseed = {start = 0, count = 0}\n", "accepted is {start = S, count = N}"),
    ("[grid]\nspeed = []\n", "accepted is a non-empty list"),
    ("[runs]\nspeed = 1.0\n", "[[runs]] must be a list of tables"),
    ("[[runs]]\nspeed = 20\n[[runs]]\nspeed = 20.0\n", "run 2 (speed = 20.0): the same run as run 1"),
    # seeds beyond int64 (the table's type) crashed the sweep after its runs (review, issue 14)
    ("[options]\nseed = 9223372036854775808\n", "accepted range is an integer from 0 to 9223372036854775807"),
    ("[grid]\nseed = {start = 9223372036854775807, count = 2}\n", "S + N - 1 <= 9223372036854775807"),
    ("[options]\nsensor-noise = \"body_acceleration=0.1\"\nsensor-seed = 9223372036854775808\n", "sensor seed"),
    # a force law without a native form on the native engine was refused only after --out was made
    ("[options]\ncontroller = \"skyhook\"\nactive = true\nengine = \"native\"\n",
     "controller 'skyhook' outputs a force and has no native law"),
])
def test_bad_spec_exits_2_before_any_work(tmp_path, capsys, text, message):
    """Catches a spec error found only after runs started (or reported as a traceback): each
    bad spec exits 2 with one line naming the value and the accepted range, and --out is not
    created."""
    spec = _spec(tmp_path, text)
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("regen-mj: error: ") and err.count("\n") == 1 and message in err, err
    assert not (tmp_path / "out").exists()


def test_folder_of_another_spec_is_refused(local_grid, tmp_path, capsys):
    """Catches a resume that mixes the results of two different specs: another spec in the same
    folder exits 4 (outputs) unless --force."""
    spec, _ = local_grid
    out = tmp_path / "out"
    sweep(_spec(tmp_path, "[options]\nduration = 0.4\nwarmup = 0.1\n"), out, progress=False)
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--quiet"]) == 4
    assert "holds a sweep of another spec" in capsys.readouterr().err


@pytest.mark.parametrize("text", ["local:0", "local:x", "local", "http://a:1", "host", "tcp://h:99999", ""])
def test_bad_dask_address_is_refused(text):
    """Catches an address that would hang or start something unintended (a cluster of 0 workers,
    a URL Dask would try for its full timeout): ParameterError naming the accepted forms."""
    with pytest.raises(ParameterError, match="accepted are local:N"):
        parse_address(text)


@pytest.mark.parametrize("command", [["tune", "lqr"], ["generator", "study", "--seed", "0"], ["sweep", "SPEC"]])
def test_every_dask_command_refuses_a_bad_address_before_work(tmp_path, capsys, command):
    """Catches a command that takes --dask but checks it only after work (or not at all): tune,
    generator study and sweep exit 2 with one line and write nothing."""
    command = [str(_spec(tmp_path, GRID)) if c == "SPEC" else c for c in command]
    capsys.readouterr()
    assert main([*command, "--out", str(tmp_path / "out"), "--dask", "local:0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--dask 'local:0': accepted are local:N" in err, err
    assert not (tmp_path / "out").exists()


def test_sweep_on_dask_equals_the_local_run(cluster, local_grid, tmp_path):
    """Catches a Dask path that computes anything differently (BLAS threads, another engine,
    rows shuffled between parts): the same spec on the 2-worker cluster gives the local table
    bit for bit."""
    spec, reference = local_grid
    summary = sweep(spec, tmp_path / "dask", dask=cluster.scheduler.address, progress=False)
    assert summary["session"]["workers"] == 2
    assert _table(tmp_path / "dask").equals(_table(reference))


def test_tune_on_dask_equals_the_local_run(cluster):
    """Catches a tune --dask that splits or orders a generation differently: the same seed gives
    the local history and choice bit for bit."""
    from regen_mj.rollout import RunConfig
    from regen_mj.tune import tune

    config = RunConfig(duration=1.0, warmup=0.2)
    local = tune("lqr", config, pop=6, gens=2, seed=1, progress=False)
    remote = tune("lqr", config, pop=6, gens=2, seed=1, progress=False, dask=cluster.scheduler.address)
    assert np.array_equal(local.history_params, remote.history_params)
    for key, value in local.history_metrics.items():
        assert np.array_equal(value, remote.history_metrics[key]), key
    assert local.chosen_params == remote.chosen_params


def test_generator_fem_on_dask_equals_the_local_run(cluster, tmp_path):
    """Catches a FEM that gives other bits on a Dask worker (the nanny's OPENBLAS_NUM_THREADS=1
    moved forces by 7e-15 N before tasks ran with the client's BLAS threads) or a cache written
    on the worker's disk: the design's characteristic equals the local ones bit for bit."""
    pytest.importorskip("skfem")
    from regen_mj.generator.fem import MeshSettings
    from regen_mj.generator.geometry import initial_geometry
    from regen_mj.generator.materials import Materials
    from regen_mj.generator.study import evaluate_designs

    # The initial design is the one whose forces moved with the BLAS thread count.
    designs, positions = [initial_geometry()], np.array([0.0, 0.01])
    kw = dict(mesh=MeshSettings.coarse(), materials=Materials())
    local, _ = evaluate_designs(designs, positions, cache=tmp_path / "local", workers=1, **kw)
    remote, _ = evaluate_designs(designs, positions, cache=tmp_path / "dask", dask=cluster.scheduler.address, **kw)
    assert len(list((tmp_path / "dask").glob("*.npz"))) == 1
    for a, b in zip(local, remote):
        a, b = a.to_arrays(), b.to_arrays()
        for key in a:
            assert np.array_equal(a[key], b[key]), key


def test_mismatched_worker_is_refused(cluster):
    """Catches a cluster whose workers run another regen-mj (results would silently differ): a
    worker reporting another source fingerprint is refused by name at connection, and a task
    sent to it anyway fails with the same error."""
    from regen_mj import distributed

    def pretend(value):
        distributed._fingerprint[:] = [value] if value else []
        return True

    cluster.run(pretend, "0000000000000000")
    try:
        with pytest.raises(VersionMismatch, match=r"worker tcp://127\.0\.0\.1:\d+ runs regen-mj .* \(source 0000000000000000\)"):
            check_workers(cluster)
        future = cluster.submit(distributed.checked_call, distributed.task_context(), sum, [1, 2], pure=False)
        with pytest.raises(VersionMismatch, match="install the same regen-mj on every worker"):
            future.result()
    finally:
        cluster.run(pretend, None)
    check_workers(cluster)


def test_killed_worker_loses_nothing(cluster, local_grid, tmp_path):
    """Catches a lost worker that loses or duplicates runs, or a summary silent about it: the
    first worker that is handed a sweep task is killed (SIGKILL) at once, with its task; Dask
    hands the task to another worker, the table equals the undisturbed run and summary.json
    lists the task that was handed out again."""
    import threading

    spec, reference = local_grid
    pids = cluster.run(os.getpid)  # before the sweep: the kill must not wait for a round trip
    outcome: dict = {}

    def run_sweep():
        try:
            outcome["summary"] = sweep(spec, tmp_path / "faults", dask=cluster.scheduler.address, progress=False)
        except BaseException as exc:  # re-raised below, in the test's thread
            outcome["error"] = exc

    thread = threading.Thread(target=run_sweep)
    thread.start()
    killed = None
    while thread.is_alive() and killed is None:
        busy = [w for w, keys in cluster.processing().items() if keys and w in pids]
        if busy:
            killed = busy[0]
            os.kill(pids[killed], signal.SIGKILL)
        time.sleep(0.001)
    thread.join()
    if "error" in outcome:
        raise outcome["error"]
    summary = outcome["summary"]
    assert killed is not None
    assert _table(tmp_path / "faults").equals(_table(reference))
    assert summary["retried"] and all(r["reschedules"] >= 1 for r in summary["retried"])
    written = json.loads((tmp_path / "faults" / "summary.json").read_text())
    assert written["retried"] == summary["retried"]


def test_sweep_benchmark_experiment_runs_quick(cluster, tmp_path):
    """Keeps experiments/sweep_benchmark.py from rotting: its quick mode runs against a cluster
    and reports throughputs for every chunk size."""
    import importlib.util

    path = Path(__file__).resolve().parent.parent / "experiments" / "sweep_benchmark.py"
    spec = importlib.util.spec_from_file_location("sweep_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    result = module.main(["--quick", "--clusters", cluster.scheduler.address, "--out", str(tmp_path / "b.json")])
    for row in result["by_chunk"].values():
        assert row["local_runs_per_s"] > 0 and row[f"{cluster.scheduler.address}_runs_per_s"] > 0
    assert json.loads((tmp_path / "b.json").read_text())["runs"] == result["runs"]


def test_runs_outside_the_valid_regime_are_warned_about(tmp_path, capsys):
    """Catches a sweep that drops what `run` warns about (review of issue 14): a class D road
    at 20 m/s lifts the wheel off for more than 1 % of the time; the summary lists the row with
    its fraction, the command says so on stderr, and a calm road is not listed."""
    spec = _spec(tmp_path, "[options]\nduration = 3.0\nspeed = 20.0\nseed = 5\n"
                           "[grid]\nroad-class = [\"A\", \"D\"]\n")
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    table = _table(tmp_path / "out").to_pylist()
    row_d = next(r["row"] for r in table if r["road_class"] == "D")
    assert [r["row"] for r in summary["regime_warnings"]] == [row_d]
    assert summary["regime_warnings"][0]["fractions"]["lift_off_fraction"] > 0.01
    assert "regen-mj: warning: 1 of 2 runs" in err and "lift_off_fraction" in err, err


def _closed_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("command", [
    ["sweep", "SPEC"],
    ["tune", "lqr", "--pop", "4", "--gens", "1", "--duration", "0.5", "--warmup", "0.1"],
    ["generator", "study", "--quick", "--seed", "0"],
])
def test_unreachable_scheduler_is_exit_5_and_creates_nothing(tmp_path, capsys, command):
    """Catches a --dask command that creates --out (sweep made the folder, its manifest and
    parts/) before finding the scheduler unreachable, or reports it as a traceback: sweep, tune
    and generator study exit 5 with one line naming the address, and --out does not exist."""
    import dask
    import distributed  # noqa: F401 - its config defaults first: a set() of them before would drop them

    if command[0] == "generator":
        pytest.importorskip("skfem")
    command = [str(_spec(tmp_path, GRID)) if c == "SPEC" else c for c in command]
    address = f"tcp://127.0.0.1:{_closed_port()}"
    capsys.readouterr()
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):  # Dask retries until then
        assert main([*command, "--out", str(tmp_path / "out"), "--dask", address]) == 5
    err = capsys.readouterr().err
    assert err.startswith("regen-mj: error: ") and err.count("\n") == 1, err
    assert f"cannot reach the scheduler at {address}" in err, err
    assert not (tmp_path / "out").exists()


def test_sweep_failing_before_its_first_part_leaves_nothing(tmp_path, capsys, monkeypatch):
    """Catches a failed sweep that leaves a half-made folder (sweep.json, an empty parts/): a
    sweep whose first task fails (a lost cluster, exit 5) or is interrupted removes the folder it
    created; one that fails after a part keeps its parts for a resume."""
    from regen_mj.errors import ServiceError

    spec = _spec(tmp_path, GRID)
    real = sweep_module.compute_task
    calls = []

    def failing(items, nthread=1):
        calls.append(1)
        if len(calls) > allowed:
            raise ServiceError("the cluster went away")
        return real(items, nthread)

    monkeypatch.setattr(sweep_module, "compute_task", failing)
    allowed = 0
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 5
    assert capsys.readouterr().err == "regen-mj: error: the cluster went away\n"
    assert not (tmp_path / "out").exists()
    calls.clear()
    allowed = 1
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--quiet"]) == 5
    assert len(list((tmp_path / "out" / "parts").glob("*.parquet"))) == 1

    def interrupted(items, nthread=1):  # SIGTERM during the first task of a new folder
        raise Terminated()

    from regen_mj.interrupts import Terminated

    monkeypatch.setattr(sweep_module, "compute_task", interrupted)
    with pytest.raises(Terminated, match=r"0 of 12 runs are kept \(nothing was written to .*new"):
        sweep(spec, tmp_path / "new", progress=False)
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("runs, alike", [
    ("[grid]\nroad-class = [\"c\", \"C\"]\n", "road-class = 'C' and 'c' are read alike"),
    ("[grid]\nroad-class = [\"C\", \" c \"]\n", "road-class = ' c ' and 'C'"),
    ("[[runs]]\n[[runs]]\nvehicle = \"default\"\n", "vehicle = 'default' and its default"),
    ("[options]\ncontroller = \"skyhook\"\n[[runs]]\nvehicle = \"paper\"\n[[runs]]\nvehicle = \"PAPER_PATH\"\n",
     "and 'paper' are read alike"),
    ("[options]\ncontroller = \"constant-current\"\n[grid]\nload = [\"Matched\", \"matched\"]\n", "load = 'matched' and 'Matched'"),
    ("[options]\ncontroller = \"constant-current\"\n[grid]\nload = [\"10\", \"10.0\"]\n", "load = '10.0' and '10'"),
    ("[[runs]]\n[[runs]]\ncontroller = \"passive\"\n", "controller = 'passive' and its default"),
    ("[[runs]]\nspeed = 20\n[[runs]]\nspeed = 20.0\n", "speed = 20.0 and 20"),
    ("[[runs]]\nseed = 3\n[[runs]]\nseed = \"3\"\n", "seed = '3' and 3"),
])
def test_one_run_spelt_two_ways_is_refused(tmp_path, capsys, runs, alike):
    """Catches a sweep whose table holds one run twice because the spec spells it two ways that
    run reads alike (road class c and C, a shipped vehicle by name and by path, an option at its
    default given and not given, --load Matched and matched, speed 20 and 20.0, seed 3 and "3"):
    exit 2 naming both runs and what is read alike, before --out is created."""
    from regen_mj.presets import packaged

    text = runs.replace("PAPER_PATH", str(packaged("vehicle", "paper")))
    spec = _spec(tmp_path, "[sweep]\n" + "[options]\nduration = 0.4\n" * ("[options]" not in text) + text)
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "run 2 (" in err and "the same run as run 1" in err and alike in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_road_class_is_shown_as_read_and_distinct_files_stay_distinct(tmp_path):
    """Catches the normalisation going too far or not far enough: road class c becomes C in the
    table (one heatmap cell with C, not two), while two vehicle files with the same text but
    different generator files beside them (a relative path) stay two runs."""
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "car.toml").write_text("[elemrd]\ngenerator = \"gen.toml\"\n")
    (tmp_path / "a" / "gen.toml").write_text("# one design\n")
    (tmp_path / "b" / "gen.toml").write_text("# another design\n")
    spec = load_spec(_spec(tmp_path, "[options]\nduration = 0.4\n[grid]\nseed = [0, 1]\n"
                                     "[[runs]]\nroad-class = \"c\"\n[[runs]]\nroad-class = \"D\"\n"))
    assert [c["road_class"] for c in sweep_module.plan(spec).columns] == ["C", "C", "D", "D"]
    digest = sweep_module.file_digest
    assert digest("vehicle", str(tmp_path / "a" / "car.toml")) != digest("vehicle", str(tmp_path / "b" / "car.toml"))
    assert digest("vehicle", "default") == digest("vehicle", str(sweep_module.Path(
        __import__("regen_mj.presets", fromlist=["packaged"]).packaged("vehicle", "default"))))


def test_interruption_while_planning_says_what_is_kept(local_grid, tmp_path, monkeypatch):
    """Catches an interruption before the runs start (reading the spec, building models in
    MuJoCo, whose bindings turn a SIGTERM into a TypeError) that escapes as a traceback or says
    nothing of the folder: a fresh sweep says nothing was written and creates no folder; a resumed
    one says its earlier runs are kept in parts/."""
    from regen_mj import interrupts

    spec, done = local_grid

    def swallowed(_spec):  # what mujoco's pybind bindings do with the handler's exception
        interrupts._received = signal.SIGTERM
        raise TypeError("incompatible function arguments")

    monkeypatch.setattr(sweep_module, "plan", swallowed)
    try:
        with pytest.raises(interrupts.Terminated, match=r"0 of 12 runs are kept \(nothing was written"):
            sweep(spec, tmp_path / "fresh", progress=False)
        assert not (tmp_path / "fresh").exists()
        with pytest.raises(interrupts.Terminated, match="the runs finished earlier are kept in .*parts"):
            sweep(spec, done, progress=False)
    finally:
        interrupts._received = None


def test_signals_wait_while_a_local_cluster_starts_or_stops():
    """Catches a SIGTERM that lands inside LocalCluster's start (measured: Dask's atexit hook then
    printed AssertionError and 'Nanny failed to start' tracebacks): inside the block the signal
    is held, the block finishes, then the interruption is raised through the handler that was
    installed (regen_mj.interrupts records it)."""
    from regen_mj import interrupts
    from regen_mj.distributed import _signals_deferred

    finished = []
    with interrupts.handled():
        with pytest.raises(interrupts.Terminated):
            with _signals_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)  # the handler runs here and must not raise
                finished.append(True)
        assert finished == [True]
        assert interrupts.interruption(RuntimeError("later")) is not None  # recorded, as a real one
        with pytest.raises(interrupts.Terminated):  # a start that fails after the signal: still stops
            with _signals_deferred():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
                raise RuntimeError("Nanny failed to start.")
    assert signal.getsignal(signal.SIGTERM) is not None


def test_generator_study_starts_its_cluster_once(tmp_path, monkeypatch):
    """Catches generator study --dask local:N starting a LocalCluster for each of its two FEM
    stages (samples, then the re-check of the chosen designs): one executor serves the whole
    study. The FEM is replaced by a cheap synthetic characteristic (the wiring is under test)."""
    import concurrent.futures as cf
    import dataclasses

    from regen_mj import distributed
    from regen_mj.generator import plots, study

    opened = []

    class Pool:  # stands for DaskExecutor: runs each task at once, here
        workers = 1

        def __init__(self, address):
            opened.append(address)

        def submit(self, fn, *args, **kwargs):
            future = cf.Future()
            future.set_result(fn(*args, **kwargs))
            return future

        def as_completed(self, futures):
            return iter(list(futures))

        def shutdown(self, *args, **kwargs):
            pass

    def synthetic(geometry, positions, mesh, materials):  # flux and cogging that vary with the design
        x = np.asarray(positions, float)
        pitch = geometry.axial_magnet_length + geometry.radial_magnet_length
        amplitude = 2.0 * geometry.magnet_thickness * geometry.radial_magnet_length
        flux = np.column_stack([amplitude * np.sin(np.pi * x / pitch + k * 2 * np.pi / 3) for k in range(3)])
        cogging = 1e4 * geometry.axial_magnet_length ** 2 / geometry.magnet_thickness
        return {"seconds": np.float64(0.0), "positions": x, "coil_flux": flux,
                "force": cogging * np.sin(2 * np.pi * x / pitch), "coenergy": np.zeros_like(x),
                "energy": np.zeros_like(x), "iron_b_max": np.ones_like(x), "polarity": np.array([1.0, -1.0, 1.0])}

    monkeypatch.setattr(distributed, "DaskExecutor", Pool)
    monkeypatch.setattr(study, "_characterise", synthetic)
    monkeypatch.setattr(plots, "plot_study", lambda *args, **kwargs: {})
    settings = dataclasses.replace(study.StudySettings.quick(), population=8, generations=2, dask="local:2")
    study.run_study(tmp_path / "study", seed=0, settings=settings)
    assert len(opened) == 1, opened
    assert len(list((tmp_path / "study" / "cache").glob("*.npz"))) == 2 + 8 + 4 + 2  # both stages ran on it
