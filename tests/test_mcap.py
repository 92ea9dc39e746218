"""MCAP logs: exact round trip, the stock reader, Foxglove message shapes, cut and corrupt files, CLI."""

from __future__ import annotations

import json
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from regen_mj.controllers import ConstantCurrent
from regen_mj import ParameterError, RunConfig, run
from regen_mj.cli import main
from regen_mj.mcaplog import (SCENE_TOPIC, SIGNALS_TOPIC, TF_TOPIC, McapRecorder, read_log)
from regen_mj.rollout import LOG_SIGNALS

CONFIG = RunConfig(duration=1.0, warmup=0.2, seed=3)


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """One ELEMRD run logged to MCAP (small chunks: several of them) with its full in-memory log."""
    path = tmp_path_factory.mktemp("mcap") / "run.mcap"
    rec = McapRecorder(path, chunk_size=64 * 1024, pose_rate=50.0)
    result = run(ConstantCurrent(0.8), CONFIG, record=True, sink=rec)
    rec.finish(result)
    return path, result


def test_round_trip_is_exact(logged):
    """read_log gives back every signal, qpos and qvel bit for bit, and the metrics as metadata."""
    path, result = logged
    log = read_log(path)
    assert log.complete
    np.testing.assert_array_equal(log.time, result.time)
    assert set(log.signals) == set(LOG_SIGNALS)
    for name in LOG_SIGNALS:
        np.testing.assert_array_equal(log.signals[name], result.log[name][:, 0], err_msg=name)
    # qpos = [zs, zs - zt] (docs/simulation.md)
    np.testing.assert_array_equal(log.qpos[:, 0], result.log["body_position"][:, 0])
    np.testing.assert_array_equal(log.qpos[:, 1], result.log["suspension_deflection"][:, 0])
    np.testing.assert_array_equal(log.qvel[:, 1], result.log["suspension_velocity"][:, 0])
    assert log.metrics == result.metrics_of()  # repr floats: exact
    config = json.loads(log.metadata["config"]["run"])
    assert config["seed"] == CONFIG.seed and config["duration"] == CONFIG.duration


def test_stock_reader_reads_foxglove_topics(logged):
    """The stock mcap reader reads the file; /tf and /scene are Foxglove JSON that match the run."""
    path, result = logged
    counts: dict[str, int] = {}
    tf_z: dict[str, list[tuple[int, float]]] = {}
    scene = None
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        for _schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == TF_TOPIC:
                msg = json.loads(message.data)
                assert msg["parent_frame_id"] == "world"
                assert message.log_time == msg["timestamp"]["sec"] * 10**9 + msg["timestamp"]["nsec"]
                tf_z.setdefault(msg["child_frame_id"], []).append((message.log_time, msg["translation"]["z"]))
            elif channel.topic == SCENE_TOPIC:
                scene = json.loads(message.data)
    assert schemas == {SIGNALS_TOPIC: "regen_mj/msg/Signals", TF_TOPIC: "foxglove.FrameTransform",
                       SCENE_TOPIC: "foxglove.SceneUpdate"}
    nsteps = CONFIG.nsteps
    assert counts[SIGNALS_TOPIC] == nsteps
    assert summary.statistics.message_count == sum(counts.values())
    # 50 poses a second for each moving body, plus the road's fixed frame once.
    assert counts[TF_TOPIC] == 2 * int(np.ceil(CONFIG.duration * 50)) + 1
    assert counts[SCENE_TOPIC] == 1
    # The body frame's height is the body's static height plus zs at that step.
    dt_ns = int(round(CONFIG.dt * 1e9))
    zs = result.log["body_position"][:, 0]
    body = np.array(tf_z["body"])
    steps = body[:, 0].astype(np.int64) // dt_ns
    height = body[:, 1] - zs[steps]
    np.testing.assert_allclose(height, height[0], atol=1e-12)
    entities = {e["id"]: e for e in scene["entities"]}
    assert set(entities) == {"world", "body", "wheel"}
    assert all(e["frame_locked"] and e["frame_id"] == e["id"] for e in entities.values())
    assert len(entities["world"]["triangles"]) == 1  # the road heightfield
    assert {c["size"]["z"] for c in entities["wheel"]["cylinders"]} >= {0.2}  # tire width 2 x 0.1 m


def test_truncated_file_reads_up_to_last_complete_chunk(logged, tmp_path):
    """A file cut short (a killed run) reads as a prefix of the run, flagged incomplete."""
    path, result = logged
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap.partial"
    cut.write_bytes(data[: len(data) // 2])
    log = read_log(cut)
    assert not log.complete
    n = len(log.time)
    assert 0 < n < CONFIG.nsteps
    np.testing.assert_array_equal(log.time, result.time[:n])
    np.testing.assert_array_equal(log.signals["force"], result.log["force"][:n, 0])
    # Only the header survives: a valid but empty-of-signals prefix is still a clear error.
    head = tmp_path / "head.mcap"
    head.write_bytes(data[:8])
    with pytest.raises(ParameterError, match="not a regen-mj log"):
        read_log(head)


def test_corrupt_and_foreign_files_are_clear_errors(logged, tmp_path):
    path, _ = logged
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(64)  # zeroes inside a compressed chunk: its CRC fails
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(ParameterError, match="corrupt"):
        read_log(bad)
    text = tmp_path / "notes.mcap"
    text.write_text("not a log\n")
    with pytest.raises(ParameterError, match="not an MCAP file"):
        read_log(text)
    other = tmp_path / "other.mcap"
    with open(other, "wb") as f:
        writer = Writer(f)
        writer.start()
        sid = writer.register_schema("x", "jsonschema", b"{}")
        cid = writer.register_channel("/x", "json", sid)
        writer.add_message(cid, log_time=0, publish_time=0, data=b"{}")
        writer.finish()
    with pytest.raises(ParameterError, match="not a regen-mj log"):
        read_log(other)
    assert main(["log", str(bad)]) == 2
    assert main(["log", str(tmp_path / "missing.mcap")]) == 2


def test_failed_run_leaves_no_file(tmp_path):
    """An exception during the run removes the partial file (nothing half-finished)."""
    path = tmp_path / "x.mcap"
    rec = McapRecorder(path)

    def sink(block):
        rec(block)
        if block.start >= 512:
            raise ParameterError("stop")

    with pytest.raises(ParameterError), rec:
        run(ConstantCurrent(0.5), CONFIG, record=False, sink=sink)
    assert list(tmp_path.iterdir()) == []


def test_cli_run_mcap_and_log(tmp_path, capsys):
    path = tmp_path / "run.mcap"
    assert main(["run", "--controller", "constant-current", "--current", "0.5", "--duration", "0.5",
                 "--warmup", "0.1", "--mcap", str(path), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert main(["log", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["complete"] and info["steps"] == 1000
    assert info["metrics"]["sma_rms"] == summary["sma_rms"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


@pytest.mark.parametrize("argv, message, status", [
    (["--mcap", "{tmp}/missing/run.mcap"], "folder '{tmp}/missing' does not exist", 4),
    (["--mcap", "{tmp}/run.txt"], "accepted file types are .mcap", 2),
    (["--mcap", "{tmp}/run.mcap", "--speed", "-1"], "speed", 2),
])
def test_cli_bad_input_writes_nothing(tmp_path, capsys, argv, message, status):
    """Exit 2 (bad input) or 4 (a folder that does not exist) with one line, before the run; no
    file and no partial file."""
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    message = message.replace("{tmp}", str(tmp_path))
    assert main(["run", "--duration", "0.2", "--warmup", "0", *argv]) == status
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and message in err
    assert list(tmp_path.iterdir()) == []
