"""One engine loop for every vehicle, on both engines (regen_mj.rollout.simulate, regen_mj.native.simulate).

* the full car on the native engine (one regen_mj.elemrd and one regen_mj.tire plugin a corner,
  no Python between physics steps) agrees with the python engine to 1e-9 on every metric, for
  every kind of controller it serves (one law for all struts, one per axle, passive);
* full car = four quarter cars holds on the native path too (decoupling inertias);
* a diverging run fails with SimulationError on both engines, quarter and full car (MuJoCo's
  warning counters are read after every `mujoco.rollout` call, as after every python block).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from regen_mj import full_car_rollout, native, rollout
from regen_mj.controllers import ConstantCurrent, PassiveDamper, Skyhook, paper_lqr
from regen_mj.errors import SimulationError
from regen_mj.full_car import CORNERS, FullCarParams, default_full_car
from regen_mj.full_car_rollout import make_tracks, per_axle
from regen_mj.params import default_vehicle
from regen_mj.road import RoadProfile, RoadSpec
from regen_mj.rollout import RunConfig


def _max_relative(a: dict, b: dict) -> tuple[float, str]:
    assert set(a) == set(b)
    worst = max(a, key=lambda k: float(np.max(np.abs(a[k] - b[k]) / np.maximum(np.abs(a[k]), 1e-300))))
    return float(np.max(np.abs(a[worst] - b[worst]) / np.maximum(np.abs(a[worst]), 1e-300))), worst


FULL_CAR_LAWS = {
    "passive per axle": lambda p: None,  # the engines' default: PassiveDamper per axle
    "constant current": lambda p: ConstantCurrent(0.7),
    "skyhook per axle": lambda p: per_axle(p, lambda axle, v: Skyhook(v)),
    "lqr-paper per axle": lambda p: per_axle(p, lambda axle, v: paper_lqr(v)),
}


@pytest.mark.parametrize("name", list(FULL_CAR_LAWS))
def test_native_full_car_matches_the_python_engine(name):
    """Catches the native full car drifting from the python one: a corner reading the wrong track
    or offset, a body point with the wrong lever arm or sign, the tire's hub bias or its force
    direction (refsite), per-axle parameters on the wrong corners, the body accelerations, the
    per-corner metrics. A 2.5 s run of the default full car (every damper dynamic, bump stops) on
    independent tracks, spanning a rollout chunk, agrees to 1e-9 relative on every metric."""
    params = default_full_car()
    config = RunConfig(duration=2.5, warmup=0.5, seed=4)
    assert config.nsteps > native.CHUNK_STEPS
    make = FULL_CAR_LAWS[name]
    python = full_car_rollout.run_full_car(make(params), config, params, coherence="none", record=False)
    ours = native.run_full_car(make(params), config, params, coherence="none", record=False)
    rel, worst = _max_relative(python.metrics, ours.metrics)
    assert rel < 1e-9, (worst, rel)
    assert ours.controller == python.controller


def test_native_full_car_matches_on_a_long_run_with_a_log_and_a_batch():
    """Catches slow drift and batch mix-ups on the native full car: 20 s of lqr-paper per axle on
    ISO-coherent tracks, a batch of two seeds against the python batch, metrics to 1e-9 and every
    logged signal (per corner and the body's) to 1e-9 of its range."""
    params = default_full_car()
    config = RunConfig(duration=20.0, warmup=2.0, seed=0)
    make = FULL_CAR_LAWS["lqr-paper per axle"]
    python = full_car_rollout.run_full_car_batch(make(params), config, params, seeds=[1, 2], record=True)
    ours = native.run_full_car_batch(make(params), config, params, seeds=[1, 2], record=True, nthread=2)
    rel, worst = _max_relative(python.metrics, ours.metrics)
    assert rel < 1e-9, (worst, rel)
    assert set(ours.log) == set(python.log)
    for signal, values in python.log.items():
        span = max(float(np.max(np.abs(values))), 1e-300)
        assert np.max(np.abs(ours.log[signal] - values)) <= 1e-9 * span, signal


def test_native_decoupled_corners_are_quarter_cars():
    """Catches a native full car whose corners differ from the native quarter car where the
    theory says they must not (decoupling inertias, identical tracks): each corner's metrics equal
    the axle's quarter car on the same road within MuJoCo's exact-rotation residue (2e-3, as the
    python engine's test_full_car.test_decoupled_corners_are_quarter_cars)."""
    params = FullCarParams().decoupled()
    config = RunConfig(duration=4.0, warmup=1.0, seed=21, road=RoadSpec(road_class="A"))
    vehicle = params.quarter_car("front")
    tracks = make_tracks(config, params, coherence="full")
    full = native.run_full_car(ConstantCurrent(0.3), config, params, road=tracks, record=False)
    for corner in CORNERS:
        track = tracks.left if corner[1] == "l" else tracks.right
        shift = round((params.body.wheelbase if corner[0] == "f" else 0.0) / track.spacing)
        road = RoadProfile(spacing=track.spacing, heights=track.heights[shift:], start=0.0)
        quarter = native.run(ConstantCurrent(0.3), config, vehicle, road=road, record=False).metrics_of()
        for key in ("sma_rms", "sws_rms", "dtl_rms", "power_dissipated_mean", "power_load_mean"):
            got = float(full.metrics[f"{key}_{corner}"][0])
            assert got == pytest.approx(quarter[key], rel=2e-3, abs=1e-9), (corner, key)


def test_a_diverging_run_fails_on_both_engines(monkeypatch):
    """Catches a native run that silently goes on after MuJoCo reset a diverged simulation (the
    reset state is finite, so only MuJoCo's warning counters tell): with the timestep checks
    switched off, a two-sided tire of 2e7 N/m (wheel hop 707 rad/s) at dt = 4 ms integrates
    unstably (semi-implicit Euler needs omega dt < 2), and both engines, quarter car and full car,
    raise SimulationError naming MuJoCo's warning."""
    from regen_mj import full_car, model

    for module in (model, full_car, full_car_rollout):
        monkeypatch.setattr(module, "check_timestep", lambda *args, **kwargs: None)
    config = RunConfig(duration=1.0, dt=0.004, warmup=0.0, seed=0)
    base = default_vehicle()
    vehicle = dataclasses.replace(base, car=dataclasses.replace(base.car, tire_stiffness=2e7, tire_lift_off=False))
    for engine in (rollout, native):
        with pytest.raises(SimulationError, match="MuJoCo warned.*unstable"):
            engine.run(PassiveDamper(1500.0), config, vehicle, record=False)
    params = default_full_car()
    stiff = {axle: dataclasses.replace(getattr(params, axle), tire_stiffness=2e7, tire_lift_off=False)
             for axle in ("front", "rear")}
    params = dataclasses.replace(params, **stiff)
    for engine in (full_car_rollout, native):
        with pytest.raises(SimulationError, match="MuJoCo warned.*unstable"):
            engine.run_full_car(None, config, params, record=False)


def test_a_diverging_simulation_in_a_native_batch_fails(monkeypatch):
    """Catches the native check reading only MuJoCo's warning counters: `mujoco.rollout` clears a
    thread's counters when it starts its next simulation, so a simulation that diverged before
    others on the same thread leaves no count. Simulation 0 of 3 (one thread) starts with a
    suspension velocity of 1e11 m/s (MuJoCo: bad qvel, reset); the batch fails naming it."""
    original = native._Layout.initial

    def initial(self, corners, roads, road_index, laws):
        state = original(self, corners, roads, road_index, laws)
        state[0, self.qvel + int(corners.suspension_dof[0])] = 1e11
        return state

    monkeypatch.setattr(native._Layout, "initial", initial)
    config = RunConfig(duration=0.5, warmup=0.1, seed=0)
    with pytest.raises(SimulationError, match="MuJoCo warned in simulation 0 "):
        native.run_batch(PassiveDamper(1500.0), config, default_vehicle(), seeds=[0, 1, 2], nthread=1)


def test_native_results_do_not_depend_on_the_chunk_size(monkeypatch):
    """Catches metrics that depend on how many steps a `mujoco.rollout` call covers (the chunk is
    bounded by memory, so it shrinks with the batch): chunks of one block (256 steps) and of the
    whole 1 s run give bit-identical metrics for a full-car batch."""
    params = default_full_car()
    config = RunConfig(duration=1.0, warmup=0.3, seed=0)
    whole = native.run_full_car_batch(ConstantCurrent(0.5), config, params, seeds=[0, 1], nthread=1)
    monkeypatch.setattr(native, "CHUNK_BYTES", 1)
    small = native.run_full_car_batch(ConstantCurrent(0.5), config, params, seeds=[0, 1], nthread=1)
    for key, value in whole.metrics.items():
        np.testing.assert_array_equal(small.metrics[key], value, err_msg=key)


# -- the public entry (regen_mj.engine): the plugin wherever a law has a native form -------------
def test_public_run_puts_the_damper_in_the_plugin(monkeypatch):
    """Catches `regen_mj.run` / `run_batch` stepping the numpy law (the 20x path, and a second
    implementation on the stepping path): a shipped law runs inside the plugin, a Python law of
    the current (ADD) in the Python loop on the plugin plant, and only an ideal force law on the
    numpy engine; the loops each call reaches are recorded, and the plugin's metrics agree with
    the numpy reference's to the documented rounding (docs/native.md)."""
    import regen_mj
    from regen_mj import engine
    from regen_mj.controllers import ADD

    reached = []
    original = rollout.simulate
    monkeypatch.setattr(rollout, "simulate", lambda *a, **k: (
        reached.append("plugin loop" if k.get("plant") is not None else "numpy loop"), original(*a, **k))[1])
    original_native = native.simulate
    monkeypatch.setattr(native, "simulate", lambda *a, **k: (reached.append("plugin law"), original_native(*a, **k))[1])
    config = RunConfig(duration=2.0, warmup=0.5)
    vehicle = default_vehicle()
    regen_mj.run(paper_lqr(vehicle), config, vehicle, record=True)
    regen_mj.run_batch(Skyhook(vehicle, c_sky=np.array([500.0, 2500.0])), config, vehicle, seeds=[0, 1], record=True)
    ours = regen_mj.run(ADD(vehicle), config, vehicle, record=False).metrics_of()
    reference = regen_mj.run(ADD(vehicle), config, vehicle, record=False, engine="python").metrics_of()
    regen_mj.run(Skyhook(vehicle, active=True), config, vehicle, record=False)
    assert reached == ["plugin law", "plugin law", "plugin loop", "numpy loop", "numpy loop"]
    for key, value in reference.items():
        if isinstance(value, float) and abs(value) > 1e-12:
            assert abs(ours[key] / value - 1) < 1e-9, key
    assert engine.choose(Skyhook(vehicle, active=True)) == "python"  # ideal active: no ELEMRD
    assert engine.choose(ADD(vehicle)) == "native"


def test_python_laws_on_the_plugin_agree_with_the_numpy_reference():
    """Catches the Python loop on the plugin plant reading a state a step late, on the wrong strut,
    or missing the self-powered loop: Python laws of the current (ADD, preview LQR, a sensed LQR)
    on the default and the self-powered vehicle, quarter car (single with a log, and batch) and
    full car per axle, equal the numpy reference's metrics and log to 1e-9."""
    from regen_mj.controllers import ADD, PreviewLQR
    from regen_mj.params import load_vehicle
    from regen_mj.sensors import Sensed, SensorSpec

    config = RunConfig(duration=1.5, warmup=0.5)
    for vehicle in (default_vehicle(), load_vehicle("self-powered")):
        for make in (lambda v: ADD(v), lambda v: PreviewLQR(v),
                     lambda v: Sensed(paper_lqr(v), SensorSpec(latency=1e-3))):
            ours = native.run(make(vehicle), config, vehicle, record=True)
            ref = rollout.run(make(vehicle), config, vehicle, record=True)
            for key, value in ref.metrics_of().items():
                if isinstance(value, float) and abs(value) > 1e-12:
                    assert abs(ours.metrics_of()[key] / value - 1) < 1e-9, key
            for name in ("force", "coil_current", "power_generated", "suspension_deflection"):
                np.testing.assert_allclose(ours.log[name], ref.log[name], rtol=1e-9, atol=1e-9, err_msg=name)
        batch = native.run_batch(ADD(vehicle), config, vehicle, seeds=[0, 1]).metrics
        ref_batch = rollout.run_batch(ADD(vehicle), config, vehicle, seeds=[0, 1]).metrics
        keep = {k: v for k, v in ref_batch.items() if np.all(np.abs(v) > 1e-12)}
        worst, key = _max_relative(keep, {k: batch[k] for k in keep})
        assert worst < 1e-9, key
    params = default_full_car()
    ours = native.run_full_car(per_axle(params, lambda axle, v: ADD(v)), config, params, record=False).metrics
    ref = full_car_rollout.run_full_car(per_axle(params, lambda axle, v: ADD(v)), config, params, record=False).metrics
    keep = {k: v for k, v in ref.items() if np.all(np.abs(v) > 1e-12)}
    worst, key = _max_relative(keep, {k: ours[k] for k in keep})
    assert worst < 1e-9, key


def test_engine_refusals_name_the_value():
    """Catches an unknown engine, or the plugin asked to run an ideal force law (no ELEMRD),
    failing late or with a raw exception instead of a ParameterError saying what is accepted."""
    from regen_mj import engine
    from regen_mj.params import ParameterError

    vehicle = default_vehicle()
    with pytest.raises(ParameterError, match="engine = 'gpu'"):
        engine.run(PassiveDamper(1500.0), RunConfig(duration=1.0), engine="gpu")
    with pytest.raises(ParameterError, match="outputs a force and has no native law"):
        engine.run(Skyhook(vehicle, active=True), RunConfig(duration=1.0), vehicle, engine="native")
    with pytest.raises(ParameterError, match="nthread"):
        engine.run_batch(PassiveDamper(1500.0), RunConfig(duration=1.0), nthread=-1)


def test_a_new_native_law_is_one_python_class():
    """Catches the native engine knowing the laws by class (an isinstance ladder): a class it has
    never seen that names the plugin's skyhook law and gives its operands runs in the plugin and
    equals `Skyhook` with the same gain bit for bit."""
    from regen_mj import engine
    from regen_mj.semiactive import SemiActiveController

    class BodyDamper(SemiActiveController):
        name = "body-damper"
        parameter_names = ("gain",)
        native_name = "skyhook"

        def __init__(self, vehicle, gain):
            super().__init__(vehicle)
            self.gain = np.asarray(float(gain))

        def desired_force(self, observation):
            return self.gain * observation.body_velocity

        def native_operands(self):
            return (self.gain,)

    vehicle = default_vehicle()
    config = RunConfig(duration=2.0, warmup=0.5)
    assert engine.choose(BodyDamper(vehicle, 1800.0)) == "native"
    ours = engine.run(BodyDamper(vehicle, 1800.0), config, vehicle, record=False).metrics_of()
    skyhook = engine.run(Skyhook(vehicle, c_sky=1800.0), config, vehicle, record=False).metrics_of()
    assert ours == skyhook


def test_native_model_holds_the_road_once():
    """Catches the road going into the native model through the spec as Python floats (190 MB for
    a 3000 s run) or a heightfield drawn where nothing shows it: the numeric equals
    `road_numeric` exactly, and without ``show_road`` the heightfield is the small flat stand-in."""
    vehicle = default_vehicle()
    config = RunConfig(duration=20.0)
    road = rollout.make_road(config)
    shown = native.build_native_quarter_car(vehicle, [road], config.speed, config.dt, "passive")
    hidden = native.build_native_quarter_car(vehicle, [road], config.speed, config.dt, "passive", show_road=False)
    for qcm in (shown, hidden):
        assert np.array_equal(qcm.model.numeric_data, native.road_numeric([road]))
    assert hidden.model.hfield_data.size < 1000 < shown.model.hfield_data.size


def test_a_subclass_that_changes_the_law_does_not_run_its_parents_c_law():
    """Catches a subclass of a shipped law that overrides desired_force inheriting its parent's
    native_name, so the plugin ran the parent's law and ignored the override (review): it runs
    in Python on the plugin plant and equals the numpy reference, not the parent."""
    from regen_mj import engine
    from regen_mj.plugin.laws import native_name

    class BodySpring(Skyhook):
        def desired_force(self, observation):
            return super().desired_force(observation) + 40000.0 * observation.body_position

    vehicle = default_vehicle()
    config = RunConfig(duration=2.0, warmup=0.5)
    assert native_name(BodySpring(vehicle)) is None and native_name(Skyhook(vehicle)) == "skyhook"
    assert engine.choose(BodySpring(vehicle)) == "native"  # the Python loop on the plugin plant
    ours = engine.run(BodySpring(vehicle), config, vehicle, record=False).metrics_of()
    reference = engine.run(BodySpring(vehicle), config, vehicle, record=False, engine="python").metrics_of()
    parent = engine.run(Skyhook(vehicle), config, vehicle, record=False).metrics_of()
    assert abs(ours["sma_rms"] / reference["sma_rms"] - 1) < 1e-9
    assert abs(ours["sma_rms"] / parent["sma_rms"] - 1) > 1e-3
