"""Task episodes in meshcat (regen_mj/episode.py, regen_mj/cli/episode.py, docs/tasks.md): the
recorded states are the episode's physics, the metrics are `regen-mj run`'s, the replay is
deterministic and draws in a browser, and bad input is one line with nothing written."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import assert_view_serves_and_ends_on_ctrl_c

from regen_mj import RunConfig, run, tasks
from regen_mj.cli import main
from regen_mj.controllers import ConstantCurrent
from regen_mj.episode import record_episode
from regen_mj.errors import ParameterError


def _engine_of(physics):
    """The rollout engine a quarter-car task's physics steps like: the numpy engine, or the
    native one for a native task physics (helper speed's NativePhysics: measured 1.5e-15 apart
    from native.run on this test's metrics)."""
    if type(physics).__name__ == "NativePhysics":
        from regen_mj import native

        return native.run
    return run


def _quarter_car_episode(time_limit: float = 0.5, seed: int = 4):
    env = tasks.load("quarter_car", "ride", task_kwargs={"random": seed, "time_limit": time_limit,
                                                          "privileged": True})
    return env, record_episode(env, tasks.ControllerPolicy(ConstantCurrent(0.6), env))


@pytest.fixture(scope="module")
def quarter_car():
    return _quarter_car_episode()


def test_recorded_states_are_the_episode_physics(quarter_car):
    """One frame per agent step (FIRST included) whose body and wheel heights are the task's
    observations and whose carrier is at the task's travel u k dt: catches a frame dropped or
    shifted by one step, the wrong qpos, or the carrier left one physics step behind."""
    env, rec = quarter_car
    n = rec.steps
    assert n == 100 and rec.qpos.shape == (n + 1, env.physics.model.nq)
    replay = rec.replay()
    sampler, bodies = replay.sampler, list(replay.scene.bodies)
    assert len(sampler.times) == n + 1 and sampler.fps == pytest.approx(1 / env.control_timestep())
    np.testing.assert_allclose(sampler.times, np.arange(n + 1) * env.control_timestep(), rtol=0, atol=1e-15)
    obs = rec.log.observation
    zs = obs["privileged/body_position"][:, 0]
    zt = zs - obs["suspension_deflection"][:, 0]
    body = sampler.positions[:, bodies.index("body"), 2]
    wheel = sampler.positions[:, bodies.index("wheel"), 2]
    assert np.ptp(zs) > 1e-3  # the road moves the car: the comparison below is not of constants
    np.testing.assert_allclose(body - body[0], zs - zs[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(wheel - wheel[0], zt - zt[0], rtol=0, atol=1e-12)
    u, dt = env.physics.speed, env.physics.timestep()
    travel = u * np.arange(n + 1) * round(env.control_timestep() / dt) * dt
    np.testing.assert_allclose(rec.mocap_pos[:, 0, 0], travel, rtol=0, atol=1e-12)
    # The meshcat animation has a key per frame for every moving body and the sliding road.
    animation = replay.commands()[-1]
    assert animation["type"] == "set_animation"
    for clip in animation["animations"]:
        assert all(len(track["keys"]) == n + 1 for track in clip["clip"]["tracks"]), clip["path"]
    # A lower frame rate keeps every 4th state (200 Hz control, 50 fps).
    assert len(rec.replay(fps=50).sampler.times) == len(range(0, n + 1, 4))


def test_episode_metrics_are_the_run_metrics(quarter_car):
    """A constant current gives the same trajectory at any control step, so the episode's metrics
    over every physics step equal `regen-mj run`'s on the episode's road (warm-up 0): catches a
    metric defined or sampled differently (a sub-step missed, the Wk filter's dt, DTL's sign)."""
    env, rec = quarter_car
    summary = rec.summary()
    assert summary["steps"] == 100 and summary["duration"] == pytest.approx(0.5)
    assert summary["return"] == pytest.approx(float(np.sum(rec.log.reward)), rel=1e-15)
    config = RunConfig(duration=0.5, warmup=0.0, seed=summary["road_seed"])
    reference = _engine_of(env.physics)(ConstantCurrent(0.6), config, env.physics.vehicle, record=False).summary()
    metrics = summary["metrics"]
    assert set(metrics) == {"sma_rms", "sma_wk_rms", "vdv", "crest_factor", "dtl_rms", "sws_rms",
                            "sws_peak", "power_load_mean"}
    for key, value in metrics.items():
        assert value == pytest.approx(reference[key], rel=1e-12, abs=0), key


def test_cli_episode_at_the_physics_step_is_the_run(capsys):
    """At --control-dt = the physics step a feedback law (skyhook) acts every step, as in the
    rollout engine, so the episode's metrics are `run`'s on its road: catches the command
    building another controller or vehicle than `run` does, or the wrong action."""
    from regen_mj.control import make_controller
    from regen_mj.params import default_vehicle

    assert main(["episode", "--task", "quarter_car/ride", "--controller", "skyhook", "--c-sky", "2500",
                 "--control-dt", "0.0005", "--duration", "0.2", "--seed", "7", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["steps"] == 400 and out["control_timestep"] == 0.0005
    vehicle = default_vehicle()
    law = make_controller("skyhook", c_sky=2500.0, vehicle=vehicle)
    # Bit for bit on the numpy task physics; a native one (the C ELEMRD law, the Python skyhook)
    # measured 9.4e-15 relative from this reference.
    reference = run(law, RunConfig(duration=0.2, warmup=0.0, seed=out["road_seed"]), vehicle,
                    record=False).summary()
    for key, value in out["metrics"].items():
        assert value == pytest.approx(reference[key], rel=1e-12, abs=0), key


@pytest.mark.parametrize("task", ["quarter_car/ride", "full_car/ride"])
def test_cli_vehicle_options_reach_the_task(capsys, task):
    """--load open leaves the generator no current (no load power), the default matched load
    harvests: catches the command's vehicle not being the one the task steps."""
    base = ["episode", "--task", task, "--controller", "constant-current", "--current", "0.5",
            "--steps", "20", "--json"]
    assert main(base) == 0 and main([*base, "--load", "open"]) == 0
    matched, open_circuit = (json.loads(line)["metrics"]["power_load_mean"]
                             for line in capsys.readouterr().out.strip().splitlines())
    assert matched > 0.1 and open_circuit == 0.0


def test_full_car_episode_draws_the_full_car_with_the_engine_metrics():
    """The full car's episode records its seven-DOF states (heave = the task's body_pose), its
    replay animates the body and four wheels with four struts, and its metrics equal
    run_full_car's: catches a quarter-car-only recorder or per-corner metrics mixed up."""
    from regen_mj.full_car_rollout import AxleControllers, run_full_car

    env = tasks.load("full_car", "ride", task_kwargs={"random": 1, "time_limit": 0.3, "privileged": True})
    law = lambda: AxleControllers(ConstantCurrent(0.3), ConstantCurrent(0.9))  # noqa: E731
    rec = record_episode(env, tasks.ControllerPolicy(law(), env))
    replay = rec.replay()
    assert replay.scene.bodies == ("body", "fl_wheel", "fr_wheel", "rl_wheel", "rr_wheel")
    assert len(replay.scene.struts) == 4
    travel = env.physics.speed * np.arange(rec.steps + 1) * 10 * env.physics.timestep()
    np.testing.assert_allclose(rec.mocap_pos[:, 0, 0], travel + env.physics.params.body.cg_to_rear_axle,
                               rtol=0, atol=1e-12)  # the engine's carrier: rear patches at u k dt
    heave = replay.sampler.positions[:, 0, 2]
    pose = rec.log.observation["privileged/body_pose"][:, 0]
    assert len(heave) == rec.steps + 1 == 61
    np.testing.assert_allclose(heave - heave[0], pose - pose[0], rtol=0, atol=1e-12)
    config = RunConfig(duration=0.3, warmup=0.0, seed=rec.summary()["road_seed"])
    reference = run_full_car(law(), config, env.physics.params, record=False).summary()
    metrics = rec.summary()["metrics"]
    assert {"heave_acc_wk_rms", "dtl_rms_fl", "sws_peak_rr", "power_load_mean"} <= set(metrics)
    for key, value in metrics.items():
        assert value == pytest.approx(reference[key], rel=1e-12, abs=1e-14), key


def test_any_policy_is_recorded():
    """A plain callable (a trained agent's policy) is recorded with max_steps; a non-callable or
    a negative step count is refused: catches a recorder tied to ControllerPolicy."""
    env = tasks.load("quarter_car", "bump", task_kwargs={"random": 0})
    seen = []

    def agent(time_step):
        seen.append(time_step.observation["suspension_velocity"][0])
        return np.array([1.5 if seen[-1] > 0 else 0.0])

    rec = record_episode(env, agent, max_steps=30)
    assert rec.steps == 30 and len(seen) == 30 and rec.qpos.shape[0] == 31
    np.testing.assert_array_equal(rec.log.action[:, 0], [1.5 if v > 0 else 0.0 for v in seen])
    assert rec.summary()["bump_start"] == env.task.bump_start
    # The recording keeps this episode's road: the next reset (another bump) leaves it alone.
    mesh = next(p for p in rec.replay().scene.primitives if p.kind == "mesh")
    env.reset()
    assert env.task.bump_start != rec.info["bump_start"]
    again = next(p for p in rec.replay().scene.primitives if p.kind == "mesh")
    np.testing.assert_array_equal(again.vertices, mesh.vertices)
    np.testing.assert_array_equal(again.pos, mesh.pos)
    top = mesh.vertices[np.argmax(mesh.vertices[:, 2])] + mesh.pos  # world frame (geom at the road's centre)
    assert top[2] > 0.04 and abs(top[0] - (rec.info["bump_start"] + 1.25)) < 0.1  # the bump's top
    with pytest.raises(ParameterError, match="callable"):
        record_episode(env, "policy")
    with pytest.raises(ParameterError, match="max_steps"):
        record_episode(env, agent, max_steps=-1)


def test_cli_html_is_deterministic_and_json_summarises(tmp_path, capsys):
    """Same seed, same bytes; another seed, another road; --json prints the summary with the
    episode's road seed and step count: catches wall-clock or unordered content in the file."""
    paths = [tmp_path / f"{name}.html" for name in ("a", "b", "c")]
    for path, seed in zip(paths, (3, 3, 4)):
        args = ["episode", "--task", "quarter_car/ride", "--controller", "skyhook", "--steps", "40",
                "--seed", str(seed), "--html", str(path), "--json"]
        assert main(args) == 0
    out = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert paths[0].read_bytes() == paths[1].read_bytes() != paths[2].read_bytes()
    assert "MeshCat.Viewer" in paths[0].read_text()
    assert out[0] == out[1] and out[0]["road_seed"] != out[2]["road_seed"]
    assert out[0]["steps"] == 40 and out[0]["task"] == "quarter_car/ride" and out[0]["controller"] == "skyhook"
    assert set(out[0]["reward_terms"]) == {"comfort", "road_holding", "energy"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.html", "b.html", "c.html"]


def test_run_html_is_reproducible_too(tmp_path):
    """`run --html` twice gives the same bytes: catches meshcat's clock-based uuid1s reaching
    the file (they made every object command differ between two identical runs)."""
    paths = [tmp_path / "a.html", tmp_path / "b.html"]
    for path in paths:
        assert main(["run", "--duration", "0.3", "--warmup", "0.1", "--html", str(path), "-q"]) == 0
    assert paths[0].read_bytes() == paths[1].read_bytes()


BAD = [
    (["--task", "quarter_car/nope"], 2, "--task 'quarter_car/nope' does not exist; available are: full_car/pitch_step"),
    (["--task", "ride"], 2, "--task 'ride' does not exist"),
    (["--task", "quarter_car/ride", "--controller", "nope"], 2, "--controller 'nope' does not exist"),
    (["--task", "quarter_car/ride", "--controller", "full-car-lqr"], 2,
     "--controller full-car-lqr drives the four struts of the full car: accepted on a full_car task"),
    (["--task", "quarter_car/bump", "--road-class", "D"], 2, "--road-class: task quarter_car/bump does not take it"),
    (["--task", "quarter_car/ride", "--view"], 2, "argument --html: not allowed with argument --view"),
    (["--task", "quarter_car/ride", "--control-dt", "0.0007"], 2, "a multiple of the physics step"),
    (["--task", "full_car/roll_bump", "--steps", "10"], 2,
     "--steps 10 (0.05 s): task full_car/roll_bump meets its event at a time drawn from 0.5 to 1.5 s"),
    (["--task", "quarter_car/bump", "--duration", "1", "--speed", "12"], 2,
     "--duration 1 s: task quarter_car/bump starts its 2.5 m bump between 5 and 10 m; at 12 m/s accepted "
     "is an episode of at least 1.04167 s"),
    (["--task", "quarter_car/ride", "--controller", "lqr", "--current", "1"], 2, "--current applies to"),
]


@pytest.mark.parametrize("extra, status, message", BAD)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, extra, status, message):
    """Each bad input exits 2 with one `regen-mj` line naming it, and no file appears (the
    --html path is checked and probed first, the file written only after the episode)."""
    steps = [] if {"--steps", "--duration"} & set(extra) else ["--steps", "5"]
    assert main(["episode", *extra, *steps, "--html", str(tmp_path / "e.html")]) == status
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("regen-mj") and message in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_bad_output_paths(tmp_path, capsys):
    """An existing file without --force and a missing folder are exit 4 (the existing file kept);
    a wrong suffix exit 2; --force overwrites it: catches a replay written over a file it was told
    to keep."""
    existing = tmp_path / "e.html"
    existing.write_text("keep")
    base = ["episode", "--task", "quarter_car/ride", "--steps", "5"]
    assert main([*base, "--html", str(existing)]) == 4
    assert main([*base, "--html", str(tmp_path / "no" / "e.html")]) == 4
    assert main([*base, "--html", str(tmp_path / "e.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"regen-mj: error: --html '{existing}' exists; pass --force to overwrite it",
                   f"regen-mj: error: --html '{tmp_path / 'no' / 'e.html'}': folder '{tmp_path / 'no'}' "
                   "does not exist (output folders are never created: make it first); not written",
                   f"regen-mj: error: --html '{tmp_path / 'e.png'}': accepted file types are .html, .htm"]
    assert existing.read_text() == "keep"
    assert main([*base, "--html", str(existing), "--force"]) == 0
    assert "MeshCat.Viewer" in existing.read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["e.html"]


def test_full_car_episode_html_draws_in_chromium(tmp_path):
    """The full-car episode's replay renders road, tires and struts in headless Chromium with no
    console output (the viewer tests' checks; REGEN_MJ_REQUIRE_BROWSER=1 makes it mandatory)."""
    from test_viewer import _chromium_or_skip, _pixel_classes, scene_drew, screenshot

    _chromium_or_skip()
    html = tmp_path / "episode.html"
    assert main(["episode", "--task", "full_car/ride", "--controller", "skyhook", "--steps", "100",
                 "--seed", "1", "--html", str(html), "--json"]) == 0
    for corner in ("fl", "fr", "rl", "rr"):
        assert _has_path(html, f"{corner}_elemrd"), corner
    console = screenshot(html, tmp_path / "episode.png", size=(960, 540))
    assert console == []
    classes = _pixel_classes(tmp_path / "episode.png")
    assert scene_drew(classes), classes
    assert classes["colours"] > 500, classes


def _has_path(html, name: str) -> bool:
    """Whether a decoded meshcat command of ``html`` names ``name`` in its path."""
    import base64

    import umsgpack

    blobs = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html.read_text(), flags=re.M)
    return any(name in umsgpack.unpackb(base64.b64decode(b)).get("path", "") for b in blobs)


def test_cli_view_serves_and_ends_on_ctrl_c():
    """--view prints a 127.0.0.1 URL that serves meshcat, and Ctrl-C ends it with status 130 and
    the server with it."""
    assert_view_serves_and_ends_on_ctrl_c("episode", "--task", "quarter_car/ride", "--steps", "20", "--view")
