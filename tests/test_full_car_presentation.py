"""The full car outside the engine: dm-control tasks, MCAP logs and the meshcat replay.

The task tests would catch a full-car task that steps differently from ``regen-mj run --model
full_car`` (a corner order, a road lookup, a start state or an observation that differs, a force
held over a control step instead of recomputed each physics step). The log tests would catch a
per-corner signal lost or renamed on the way to the file; the replay tests a strut hidden in the
tire, a primitive drawn in the wrong place, or a visual edit that changes the dynamics.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from regen_mj.controllers.full_car_lqr import FullCarLQR
from regen_mj import tasks
from regen_mj.tasks import full_car as full_car_task
from regen_mj.control import make_controller
from regen_mj.episode import record_episode
from regen_mj.full_car import CORNERS, FullCarParams, build_full_car
from regen_mj.full_car_rollout import CORNER_SIGNALS, BODY_SIGNALS, make_tracks, per_axle, run_full_car
from regen_mj.mcaplog import McapRecorder, read_log
from regen_mj.rollout import RunConfig

DT = 5e-4
EPISODE = 0.7  # [s] equivalence episodes: 1400 physics steps (the events come at 0.5 s)


def _skyhook(params):
    return per_axle(params, lambda axle, vehicle: make_controller("skyhook", vehicle=vehicle))


def _engine_signals(result, name: str) -> np.ndarray:
    """(n, 4) of ``<name>_<corner>`` from an engine log."""
    return np.stack([result.log[f"{name}_{c}"][:, 0] for c in CORNERS], axis=1)


def _through_task_and_engine(task: str, make, control_timestep: float = DT, engine: str = "python", **kwargs):
    params = FullCarParams()
    env = tasks.load("full_car", task, task_kwargs={"random": 5, "time_limit": EPISODE, "params": params,
                                                    "engine": engine, **kwargs},
                     environment_kwargs={"control_timestep": control_timestep})
    recording = record_episode(env, tasks.ControllerPolicy(make(params), env))
    episode = recording.log
    episode.signals = recording.signals  # each sub-step's last_interval signals, (n, ...)
    episode.metrics = recording.summary()["metrics"]
    physics = env.physics
    config = RunConfig(duration=EPISODE, warmup=0.0, dt=DT, speed=physics.speed, seed=env.task.road_seed)
    result = run_full_car(make(params), config, params, road=physics.road)
    return env, episode, result


# -- tasks ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ["python", "native"])
@pytest.mark.parametrize("task,make", [("ride", _skyhook), ("roll_bump", FullCarLQR), ("pitch_step", FullCarLQR)])
def test_controller_through_task_equals_engine_bit_for_bit(task, make, engine):
    """A per-axle skyhook and the full-car LQR (which reads qpos, qvel): the trajectory of
    ``regen-mj run --model full_car --engine python``, bit for bit on the python task; on the
    native task (the plugins' force law, the Python controller deciding the four currents every
    physics step) to 1e-9 of each signal's range: catches an observation read from the wrong
    sub-step, a corner order or track mixed up in the plugins, a current applied a step late."""
    kwargs = {} if task == "ride" else {"event_range": (0.5, 0.5)}
    env, episode, result = _through_task_and_engine(task, make, engine=engine, **kwargs)
    assert type(env.physics) is (full_car_task.NativePhysics if engine == "native" else full_car_task.Physics)
    n = episode.action.shape[0]
    assert n == round(EPISODE / DT) == len(result.time)
    obs = episode.observation

    def same(actual, expected, key):
        if engine == "python":
            np.testing.assert_array_equal(actual, expected, err_msg=key)
        else:
            np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-9 * np.ptp(expected), err_msg=key)

    for key in ("suspension_deflection", "suspension_velocity"):
        same(obs[key][:n], _engine_signals(result, key), key)
    same(obs["body_acceleration"][1:], _engine_signals(result, "body_acceleration"), "body_acceleration")
    same(episode.signals["force"], _engine_signals(result, "force"), "force")
    if engine == "python":
        same(episode.action, _engine_signals(result, "coil_current"), "coil_current")  # in [0, I_max]
    # (Not on the native task: at rest the semi-active layer's current is ill-conditioned in the
    # velocity, I = C1^-1(a / tanh(v / v_eps)); measured, a pitch rate of 4e-19 rad/s on one
    # engine and 0 on the other gave LQR currents 4 % apart at step 3, with forces equal.)
    # pitch and roll together (to 1e-9 of their joint range): on pitch_step the roll is rounding noise
    same(obs["body_accelerations"][1:, 1:], np.stack([result.log["pitch_acc"][:, 0], result.log["roll_acc"][:, 0]],
                                                     axis=1), "pitch_acc, roll_acc")
    assert np.ptp(obs["suspension_deflection"]) > 1e-3  # the car moved: the comparison means something
    reference = result.metrics_of()  # the episode's metrics (every sub-step, no warm-up) are run's
    assert {"heave_acc_wk_rms", "dtl_rms_fl", "power_load_mean"} <= set(episode.metrics)
    for key, value in episode.metrics.items():  # abs 1e-12: pitch_step's roll is rounding (1e-15 rad/s^2)
        assert value == pytest.approx(reference[key], rel=1e-9 if engine == "native" else 1e-12, abs=1e-12), key
    if task == "roll_bump":  # the bump under the left track rolls the car
        assert np.max(np.abs(result.log["roll"][:, 0])) > 1e-3


@pytest.mark.parametrize("policy", ["constant", "skyhook"])
def test_native_task_constant_currents_equal_the_python_task_and_both_engines(policy):
    """Four constant currents (or a per-axle skyhook deciding them) held over 5 ms agent steps
    (10 sub-steps in one rollout call): the native task's observations (1e-9 of each one's
    range), rewards and reward terms (1e-9 relative) and episode metrics are the python task's,
    and (constant currents) its episode metrics `run_full_car`'s on both engines (1e-9 relative)
    on the episode's road: catches a track fed to the wrong tire plugin, a road not refilled in
    place, a sub-step signal (DTL, load power, body accelerations) read from the wrong slot or
    sub-step, an observation filled before the step, which move these by far more than 1e-9."""
    from regen_mj import native
    from regen_mj.controllers import ConstantCurrent

    currents = np.array([0.2, 0.6, 1.0, 1.4])
    recordings = {}
    for engine in ("python", "native"):
        # The skyhook on the ride road: a car at rest (roll_bump's first 0.5 s) makes the semi-active
        # layer's current ill-conditioned (1e-18 m/s velocities), and the held current then meets
        # the bump; on the ride road the car moves from the first agent step on.
        task, extra = ("roll_bump", {"event_range": (0.5, 0.6)}) if policy == "constant" else ("ride", {})
        env = tasks.load("full_car", task, task_kwargs={"random": 3, "time_limit": 1.0, "engine": engine,
                                                         "privileged": True, **extra})
        agent = ((lambda time_step: currents) if policy == "constant"
                 else tasks.ControllerPolicy(_skyhook(env.physics.params), env))
        recordings[engine] = (env, record_episode(env, agent))
    env, native_rec = recordings["native"]
    python_rec = recordings["python"][1]
    assert type(env.physics) is full_car_task.NativePhysics and native_rec.steps == 200
    for key, expected in python_rec.log.observation.items():
        actual = native_rec.log.observation[key]
        assert np.ptp(expected) > 0, key
        np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-9 * np.ptp(expected), err_msg=key)
    np.testing.assert_allclose(native_rec.log.reward, python_rec.log.reward, rtol=1e-9, atol=0)
    for key, expected in python_rec.log.reward_terms.items():  # 1e-9 of the term's largest value (at rest
        # the energy term is 1e-33: rounding of the rest state's 1e-18 m/s velocities)
        np.testing.assert_allclose(native_rec.log.reward_terms[key], expected, rtol=0,
                                   atol=1e-9 * np.max(np.abs(expected)), err_msg=key)
    assert np.ptp(native_rec.log.reward) > 0
    summary = native_rec.summary()
    config = RunConfig(duration=1.0, warmup=0.0, dt=DT, speed=env.physics.speed, seed=summary["road_seed"])
    metrics = summary["metrics"]
    assert {"heave_acc_wk_rms", "roll_acc_rms", "dtl_rms_fl", "power_load_mean_rr"} <= set(metrics)
    for run in ((run_full_car, native.run_full_car) if policy == "constant" else ()):
        reference = run(ConstantCurrent(currents), config, env.physics.params, road=env.physics.road,
                        record=False).summary()
        for key, value in metrics.items():
            assert value == pytest.approx(reference[key], rel=1e-9, abs=0), (run.__module__, key)
    for key, value in python_rec.summary()["metrics"].items():
        assert metrics[key] == pytest.approx(value, rel=1e-9, abs=0), key


@pytest.mark.parametrize("engine", ["python", "native"])
def test_held_current_over_a_control_step_recomputes_the_force_each_substep(engine):
    """10 physics steps a control step: the coil current is held, the ELEMRD force follows the state."""
    env = tasks.load("full_car", "ride", task_kwargs={"random": 1, "time_limit": 0.05, "params": FullCarParams(),
                                                      "engine": engine})
    env.reset()
    env.step(np.array([0.2, 0.6, 1.0, 1.4]))
    s = env.physics.last_interval()
    assert s["force"].shape == (10, 4)
    np.testing.assert_array_equal(s["coil_current"], np.tile([0.2, 0.6, 1.0, 1.4], (10, 1)))
    assert np.all(np.ptp(s["force"], axis=0) > 0)
    assert np.all(s["force"] * s["suspension_velocity"] >= 0)  # semi-active: dissipative only


def test_ride_road_is_the_cli_road_of_the_episode_seed():
    env = tasks.load("full_car", "ride", task_kwargs={"random": 9, "time_limit": 0.3, "coherence": "none"})
    env.reset()
    config = env.task.config
    expected = make_tracks(config, FullCarParams(), coherence="none", seed=env.task.road_seed)
    np.testing.assert_array_equal(env.physics.road.left.heights, expected.left.heights)
    np.testing.assert_array_equal(env.physics.road.right.heights, expected.right.heights)


def test_ride_scales_come_from_the_axle_quarter_cars():
    from regen_mj.analysis import road_input_power, stationary_rms

    env = tasks.load("full_car", "ride", task_kwargs={"random": 0, "time_limit": 0.2})
    params, spec = FullCarParams(), env.task.config.road
    cars = [params.quarter_car(a).car for a in ("front", "rear")]
    exact = [stationary_rms(c, c.passive_damping, spec, 20.0) for c in cars]
    scales = env.task.scales
    assert scales["comfort_scale"] == 0.5 * (exact[0].sma_rms + exact[1].sma_rms)
    assert scales["holding_scale"] == 0.5 * (exact[0].dtl_rms + exact[1].dtl_rms)
    assert scales["power_scale"] == 2.0 * sum(road_input_power(c, spec, 20.0) for c in cars)
    assert scales["pitch_scale"] == scales["comfort_scale"] / (0.5 * params.body.wheelbase)


@pytest.mark.parametrize("engine", ["python", "native"])
def test_physics_copy_continues_identically(engine):
    """Catches a copy that shares or drops a state (mjData, plugin states, strut drive, episode step)."""
    env = tasks.load("full_car", "roll_bump", task_kwargs={"random": 2, "time_limit": 1.0,
                                                            "event_range": (0.5, 0.5), "engine": engine})
    env.reset()
    for _ in range(5):
        env.step(np.full(4, 0.7))
    twin = env.physics.copy()
    for physics in (env.physics, twin):
        for current in (0.2, 1.4, 0.0):
            physics.set_command(np.full(4, current))
            physics.step(10)
    for key in ("body_pose", "coil_current", "body_rates", "suspension_velocity", "body_acceleration", "strut_force",
                "road_height", "wheel_acceleration"):
        np.testing.assert_array_equal(getattr(env.physics, key)(), getattr(twin, key)(), err_msg=key)


@pytest.mark.parametrize("task,kwargs,match", [
    ("ride", {"coherence": "partial"}, "coherence = 'partial'"),
    ("ride", {"action": "torque"}, "action = 'torque'"),
    ("ride", {"scales": {"comfort_scale": 1.0, "yaw_scale": 1.0}}, "yaw_scale"),
    ("ride", {"reward_weights": {"comfort": 1.0}}, "reward_weights"),
    ("roll_bump", {"event_range": (0.1, 0.5)}, "event_range"),
    ("pitch_step", {"event_range": (0.5, 3.0)}, "event_range"),
    ("ride", {"timestep": 0.002}, "timestep"),
])
def test_bad_task_options_raise_parameter_error(task, kwargs, match):
    from regen_mj.params import ParameterError

    with pytest.raises(ParameterError, match=match):
        tasks.load("full_car", task, task_kwargs={"time_limit": 1.0, **kwargs})


def test_bad_actions_raise_parameter_error():
    from regen_mj.params import ParameterError

    env = tasks.load("full_car", "ride", task_kwargs={"random": 0, "time_limit": 0.2})
    env.reset()
    for action in (np.array([0.5]), np.array([0.5, 0.5, np.nan, 0.5])):
        with pytest.raises(ParameterError, match="four finite current values"):
            env.step(action)
    with pytest.raises(ParameterError, match="this task takes 'current'"):
        tasks.ControllerPolicy(make_controller("passive", damping=1500.0), env)


# -- MCAP ------------------------------------------------------------------------------------------
def test_mcap_round_trip_is_exact_per_corner(tmp_path):
    """Every body signal and <signal>_<corner> comes back bit for bit; corners() stacks them (n, 4)."""
    path = tmp_path / "full.mcap"
    params = FullCarParams()
    config = RunConfig(duration=0.3, warmup=0.1, seed=2)
    rec = McapRecorder(path, chunk_size=64 * 1024)
    result = run_full_car(_skyhook(params), config, params, record=True, sink=rec)
    rec.finish(result, extra={"vehicle": {"model": "full_car"}})
    log = read_log(path)
    assert log.complete and len(log.time) == config.nsteps
    expected = list(BODY_SIGNALS) + [f"{s}_{c}" for s in CORNER_SIGNALS for c in CORNERS]
    assert set(expected) <= set(log.signals) and set(log.signals) == set(result.log)
    for name in log.signals:
        np.testing.assert_array_equal(log.signals[name], result.log[name][:, 0], err_msg=name)
    np.testing.assert_array_equal(log.corners("suspension_deflection"), _engine_signals(result, "suspension_deflection"))
    fcm = build_full_car(params)
    np.testing.assert_array_equal(log.qpos[:, fcm.suspension_qpos], _engine_signals(result, "suspension_deflection"))
    np.testing.assert_array_equal(log.qpos[:, fcm.body_qpos[1]], result.log["pitch"][:, 0])
    assert log.metrics == result.metrics_of()
    assert log.transforms == 5 * int(np.ceil(config.duration * 100)) + 1  # 5 moving bodies at 100 Hz, road once
    with pytest.raises(KeyError, match="no per-corner signal 'heave'"):
        log.corners("heave")


# -- CLI -------------------------------------------------------------------------------------------
def test_cli_full_car_html_and_mcap(tmp_path, capsys):
    from regen_mj.cli import main

    html, mcap = tmp_path / "car.html", tmp_path / "car.mcap"
    # 0.8 s: the rears pass the bump at 0.74 s (a run ending before its event is refused)
    argv = ["run", "--model", "full_car", "--duration", "0.8", "--warmup", "0.05", "--scenario", "roll-bump",
            "--controller", "skyhook", "--json"]
    assert main(argv + ["--html", str(html), "--mcap", str(mcap)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert "MeshCat.Viewer" in html.read_text()
    log = read_log(mcap)
    assert {k: float(v) for k, v in log.metrics.items()} == pytest.approx(
        {k: summary[k] for k in log.metrics}, rel=1e-15)
    assert json.loads(log.metadata["config"]["vehicle"])["body"]["mass"] == FullCarParams().body.mass
    # Bad paths: a missing folder is an output error (4), a wrong suffix bad input (2); nothing written.
    assert main(argv + ["--mcap", str(tmp_path / "no" / "car.mcap")]) == 4  # missing folder: an output error
    assert main(argv + ["--html", str(tmp_path / "car.png")]) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["car.html", "car.mcap"]


# -- the replay ------------------------------------------------------------------------------------
def test_struts_stand_clear_of_the_tires_and_visuals_leave_dynamics_alone():
    """Each strut stands behind its tire (not hidden inside it), for any wheel radius; the visual
    geoms weigh nothing and collide with nothing. (The equivalence tests above and
    tests/test_full_car.py hold the trajectories themselves.)"""
    import dataclasses

    from regen_mj.viz import scene_from_model

    for radius in (0.3, 0.4):
        params = FullCarParams()
        params = dataclasses.replace(params, front=dataclasses.replace(params.front, wheel_radius=radius),
                                     rear=dataclasses.replace(params.rear, wheel_radius=radius))
        model = build_full_car(params).model
        scene = scene_from_model(model)
        for strut in scene.struts:
            assert -strut.lower_anchor[0] > radius + 0.045  # behind the tread by more than the housing radius
            assert strut.lower_anchor[1] == 0.0 and strut.length > 0.3
        assert model.ngeom == sum(model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
                                  for g in range(model.ngeom))
        wheel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "fl_wheel")
        assert model.body_mass[wheel] == params.front.unsprung_mass  # inertiafromgeom="false"


def test_replay_road_carries_both_tracks():
    """The road mesh's rows under the wheels (y = +-T/2) are the left and right tracks exactly."""
    from regen_mj.viz import scene_from_model

    params = FullCarParams()
    tracks = make_tracks(RunConfig(duration=0.5, warmup=0.1, seed=4), params, coherence="none")
    model = build_full_car(params, left=tracks.left, right=tracks.right).model
    road = next(p for p in scene_from_model(model).primitives if p.name == "road")
    nx = tracks.left.nx
    rows = road.vertices.reshape(4, nx, 3)  # data rows along y: right, right, left, left
    half = 0.5 * params.body.track_front
    np.testing.assert_allclose(rows[1, :, 1], -half, rtol=0, atol=1e-12)
    np.testing.assert_allclose(rows[2, :, 1], half, rtol=0, atol=1e-12)
    base = float(model.geom_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "road")][2])
    # float32 heightfield data: heights come back to ~1e-7 of the elevation span
    for row, track in ((1, tracks.right), (2, tracks.left)):
        np.testing.assert_allclose(rows[row, :, 2] + base, track.heights, rtol=0, atol=1e-7 * np.ptp(track.heights) + 1e-12)
    assert not np.allclose(rows[1, :, 2], rows[2, :, 2])  # incoherent tracks differ


def test_replay_nests_no_primitive_under_another():
    """A capsule's caps ('name/cap_top') must not be drawn in its cylinder's frame."""
    from regen_mj.viz import Replay

    rec = Replay(fps=10)
    run_full_car(None, RunConfig(duration=0.2, warmup=0.1, seed=1), record=False, sink=rec)
    commands = rec.commands()
    object_paths = {c["path"] for c in commands if c["type"] == "set_object"}
    for path in object_paths:
        assert not any(other != path and other.startswith(path + "/") for other in object_paths), path
    assert any(p.endswith("fl_knuckle:cap_top") for p in object_paths)


def test_full_car_replay_draws_in_chromium(tmp_path):
    """The static replay of the full car renders road, tires and struts, with no console output."""
    from test_viewer import _pixel_classes, scene_drew, screenshot

    from regen_mj.viz import Replay, write_html

    rec = Replay(fps=30)
    run_full_car(None, RunConfig(duration=0.5, warmup=0.1, seed=1), record=False, sink=rec)
    html = tmp_path / "full_car.html"
    write_html(html, rec.commands())
    console = screenshot(html, tmp_path / "full_car.png")
    assert console == []
    classes = _pixel_classes(tmp_path / "full_car.png")
    assert scene_drew(classes), classes
    assert classes["colours"] > 500, classes


def test_docs_picture_is_small():
    png = Path(__file__).resolve().parent.parent / "docs" / "replay_full_car.png"
    assert png.is_file() and png.stat().st_size < 300_000
