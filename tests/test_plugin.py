"""The native plugins (regen_mj/plugin/elemrd.c) against the numpy reference, and the native engine.

* the ELEMRD plugin's force and states equal `ElemrdDynamics` (the numpy law) over 20 000 random
  states for every variant: the paper's analytic law, FEM tables, with every dynamic, open circuit;
* each control law in the plugin commands the current the Python controller does, state by state;
* `regen_mj.native` and `regen_mj.rollout` agree on every metric of every law (short runs here;
  docs/native.md reports the 60 s comparison, and one 60 s run is checked below);
* models/quarter_car.xml in plain MuJoCo (`MjModel.from_xml_path` and `mujoco.rollout`, no
  regen_mj code in the loop) gives the numpy engine's metrics;
* Batch with the plugins is bit-identical to single MjData stepping;
* a bad config fails when the model is compiled, naming the key; a library built for another
  mujoco is refused at load.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np
import pytest

import regen_mj
from regen_mj import native, rollout
from regen_mj.control import Observation
from regen_mj.controllers import (PID, ConstantCurrent, Groundhook, Hybrid, PassiveDamper, Skyhook,
                                  paper_lqr)
from regen_mj.elemrd import Elemrd, ElemrdDynamics
from regen_mj.errors import ServiceError
from regen_mj.model import build_quarter_car, model_path
from regen_mj.params import VehicleParams, default_vehicle

NSTATES = 20_000


def _variants() -> dict[str, VehicleParams]:
    paper, default = VehicleParams(), default_vehicle()
    return {
        "paper (cosine ke, instantaneous)": paper,
        "FEM tables, instantaneous": dataclasses.replace(
            paper, elemrd=dataclasses.replace(paper.elemrd, generator=default.elemrd.generator)),
        "default (FEM tables, every dynamic)": default,
        "cosine ke with every dynamic": dataclasses.replace(paper, elemrd=dataclasses.replace(
            default.elemrd, generator=None)),
        "first-order driver only, open circuit": dataclasses.replace(paper, elemrd=dataclasses.replace(
            paper.elemrd, driver_time_constant=0.002, mr_time_constant=0.004, load_resistance=math.inf,
            winding_inductance=0.05)),
    }


def _one_step(vehicle: VehicleParams, x, v, ctrl, states: dict) -> tuple[np.ndarray, np.ndarray]:
    """The plugin's compute once per state (mj_forward, law "current"): force (n,), pending states (n, 5)."""
    qc = build_quarter_car(vehicle, engine="native")
    m, d = qc.model, mujoco.MjData(qc.model)
    adr = int(m.plugin_stateadr[m.actuator_plugin[qc.elemrd_actuator]])
    n = len(x)
    force, pending = np.empty(n), np.empty((n, 5))
    for k in range(n):
        d.qpos[qc.suspension_qpos], d.qvel[qc.suspension_dof] = x[k], v[k]
        d.ctrl[qc.elemrd_actuator] = ctrl[k]
        for offset, values in states.items():
            d.plugin_state[adr + offset] = values[k]
        mujoco.mj_forward(m, d)
        force[k] = d.actuator_force[qc.elemrd_actuator]
        pending[k] = d.plugin_state[adr + native.STATE_ACCEL + 1:adr + native.STATE_ACCEL + 6]
    return force, pending


@pytest.mark.parametrize("variant", list(_variants()))
def test_plugin_force_and_states_equal_the_numpy_law(variant):
    """Catches any difference between the C law and `ElemrdDynamics.step` (a term, its sign, a
    wrong constant, the table lookup, the driver's voltage clamp, a lag factor, the order of
    update and use, Ra = inf): over 20 000 random states (x, v, command outside [0, I_max] too,
    previous coil current, yield force and generator current) the force agrees to 1e-12 of the
    size of its parts, the states to 1e-12, and so the electrical outputs the engines compute from
    them (EMF, generator current, powers) to 1e-12."""
    vehicle = _variants()[variant]
    law = Elemrd(vehicle.elemrd)
    rng = np.random.default_rng(11)
    x = rng.uniform(-0.07, 0.07, NSTATES)  # beyond the FEM table's ends too
    v = rng.uniform(-1.5, 1.5, NSTATES)
    v[:200] = rng.uniform(-0.03, 0.03, 200)  # the pre-yield zone
    ctrl = rng.uniform(-0.3, 1.8, NSTATES)
    prev = {native.STATE_COIL: rng.uniform(0, 1.5, NSTATES), native.STATE_YIELD: rng.uniform(0, 1400, NSTATES),
            native.STATE_GENERATOR: rng.uniform(-4, 4, NSTATES)}
    dyn = ElemrdDynamics(law, NSTATES, 5e-4)
    dyn.coil_current = prev[native.STATE_COIL].copy()
    dyn.yield_force = prev[native.STATE_YIELD].copy()
    dyn.generator_current = prev[native.STATE_GENERATOR].copy()
    expected = dyn.step(ctrl, x, v)
    force, pending = _one_step(vehicle, x, v, ctrl, prev)
    p = vehicle.elemrd
    scale = (p.viscous_damping * np.abs(v) + np.abs(law.back_emf_coefficient(x)) * (np.abs(v) / law.circuit_resistance
             + np.abs(prev[native.STATE_GENERATOR])) + 1400.0 + np.abs(law.cogging_force(x)))
    assert np.max(np.abs(force - expected) / scale) < 1e-12
    np.testing.assert_allclose(pending[:, 1], dyn.coil_current, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(pending[:, 2], dyn.yield_force, rtol=1e-12, atol=1e-12)
    generator = pending[:, 3] if law.inductive else None
    if law.inductive:
        np.testing.assert_allclose(pending[:, 3], dyn.generator_current, rtol=1e-12, atol=1e-15)
    ours = law.evaluate(x, v, pending[:, 2], pending[:, 1], generator)
    ref = law.evaluate(x, v, dyn.yield_force, dyn.coil_current, dyn.generator_current if law.inductive else None)
    for name in ("emf", "generator_current", "power_generated", "power_load", "power_copper", "power_coil"):
        np.testing.assert_allclose(getattr(ours, name), getattr(ref, name), rtol=1e-12, atol=1e-12, err_msg=name)


LAWS = {
    "skyhook": lambda veh: Skyhook(veh),
    "groundhook": lambda veh: Groundhook(veh),
    "hybrid": lambda veh: Hybrid(veh),
    "lqr": lambda veh: paper_lqr(veh),
    "pid": lambda veh: PID(veh),
    "skyhook unsaturated": lambda veh: Skyhook(veh, saturate=False),
}


@pytest.mark.parametrize("name", list(LAWS))
def test_plugin_laws_command_the_python_controllers_current(name):
    """Catches a control law in C that differs from its Python original (an observation read
    wrongly: wheel velocity, tire deflection, the one-step-old body acceleration, the PID's leaky
    integral; the clipping layer's demand, dissipativity rule, saturation or C1 inverse): over
    2 000 random states the plugin's commanded current equals the controller's to 1e-12 A and the
    PID's updated integral equals the Python one."""
    vehicle = VehicleParams()
    n = 2000
    rng = np.random.default_rng(5)
    x, v = rng.uniform(-0.05, 0.05, n), rng.uniform(-1.0, 1.0, n)
    zs, bv = rng.uniform(-0.05, 0.05, n), rng.uniform(-1.0, 1.0, n)
    zr, accel = rng.uniform(-0.05, 0.05, n), rng.uniform(-5, 5, n)
    integral = rng.uniform(-0.2, 0.2, n)
    controller = LAWS[name](vehicle)
    law = native.native_law(controller, n, 5e-4)  # resets the controller for n simulations
    if isinstance(controller, PID):
        controller._integral[:] = integral
    expected = controller(Observation(body_position=zs, suspension_deflection=x, suspension_velocity=v,
                                      body_velocity=bv, body_acceleration=accel, road_height=zr))
    states = {native.STATE_INTEGRAL: integral, native.STATE_ACCEL: accel}
    built = native.build_native_quarter_car(
        vehicle, [rollout.make_road(rollout.RunConfig(duration=1.0, warmup=0.0))], 20.0, 5e-4, law.name, law.saturate)
    m, d = built.model, mujoco.MjData(built.model)
    adr = int(m.plugin_stateadr[m.actuator_plugin[built.elemrd_actuator]])
    tire = int(m.plugin_stateadr[m.actuator_plugin[built.tire_actuator]])
    start = int(m.numeric_adr[0])
    command, new_integral = np.empty(n), np.empty(n)
    for k in range(n):
        d.qpos[built.suspension_qpos], d.qvel[built.suspension_dof] = x[k], v[k]
        d.qpos[built.heave_qpos], d.qvel[built.heave_dof] = zs[k], bv[k]
        d.plugin_state[adr:adr + native.NPARAM] = law.params[k]
        for offset, values in states.items():
            d.plugin_state[adr + offset] = values[k]
        # The road under the patch at d.time = 0 (x = 0) is the profile's first sample.
        m.numeric_data[start + 4] = zr[k]
        d.plugin_state[tire] = 0.0
        mujoco.mj_forward(m, d)
        command[k] = d.plugin_state[adr + native.STATE_ACCEL + 1]
        new_integral[k] = d.plugin_state[adr + native.STATE_ACCEL + 5]
    np.testing.assert_allclose(command, expected, rtol=0, atol=1e-12)
    if isinstance(controller, PID):
        np.testing.assert_allclose(new_integral, controller._integral, rtol=1e-15, atol=0)


ENGINE_LAWS = {
    "constant-current": lambda veh: ConstantCurrent(0.8),
    "passive": lambda veh: PassiveDamper(1500.0),
    "skyhook": lambda veh: Skyhook(veh),
    "groundhook": lambda veh: Groundhook(veh),
    "hybrid": lambda veh: Hybrid(veh),
    "lqr-paper": lambda veh: paper_lqr(veh),
    "pid": lambda veh: PID(veh),
}


def _max_relative(a: dict, b: dict) -> tuple[float, str]:
    worst = max(a, key=lambda k: abs(a[k][0] - b[k][0]) / max(abs(a[k][0]), 1e-300))
    return abs(a[worst][0] - b[worst][0]) / max(abs(a[worst][0]), 1e-300), worst


@pytest.mark.parametrize("vehicle_name", ["paper", "default"])
@pytest.mark.parametrize("name", list(ENGINE_LAWS))
def test_native_engine_matches_the_python_engine(name, vehicle_name):
    """Catches the native engine drifting from the numpy one on any metric for any law, either
    vehicle (a law, the road under the patch, the state recorded at the wrong step, the chunking
    of rollout calls, the metric blocks): a 3 s run with 1 s warm-up spanning a chunk boundary
    (CHUNK_STEPS) agrees to 1e-9 relative on every metric."""
    vehicle = VehicleParams() if vehicle_name == "paper" else default_vehicle()
    config = rollout.RunConfig(duration=3.0, warmup=1.0, seed=3)
    assert config.nsteps > native.CHUNK_STEPS
    python = rollout.run(ENGINE_LAWS[name](vehicle), config, vehicle, record=False)
    ours = native.run(ENGINE_LAWS[name](vehicle), config, vehicle, record=False)
    assert set(ours.metrics) == set(python.metrics)
    rel, worst = _max_relative(python.metrics, ours.metrics)
    assert rel < 1e-9, (worst, rel)
    assert ours.controller == python.controller


def test_native_engine_matches_on_a_60_s_run_with_a_log():
    """Catches slow drift (accumulated time, the road index at long distances, the last chunk)
    on the paper's 60 s run: lqr-paper on the default vehicle agrees to 1e-9 on every metric;
    the full logs agree to 1e-9 of each signal's range over the first 30 s, and to 1e-6 over
    all 60 s (a wrong time or road index would differ by percents).

    Why two bounds: the two engines differ in the last bits (glibc's tanh/cos against numpy's
    SIMD ones), and the clipped law's switching on sign(F_a v) amplifies such differences on a
    rough road: measured on this run, no log signal differs by more than 1e-12 of its range
    before t = 35 s, and by t = 51 s the coil current differs by 4-6e-9 of its range (9 steps
    above 1e-9), the deflection by 1.5e-10. The metrics, sums over the run, stay within 1e-9."""
    vehicle = default_vehicle()
    config = rollout.RunConfig(duration=60.0, warmup=5.0, seed=1)
    python = rollout.run(paper_lqr(vehicle), config, vehicle, record=True)
    ours = native.run(paper_lqr(vehicle), config, vehicle, record=True)
    rel, worst = _max_relative(python.metrics, ours.metrics)
    assert rel < 1e-9, (worst, rel)
    early = int(round(30.0 / config.dt))
    for signal, values in python.log.items():
        span = max(float(np.max(np.abs(values))), 1e-300)
        difference = np.abs(ours.log[signal] - values)
        assert np.max(difference[:early]) <= 1e-9 * span, signal
        assert np.max(difference) <= 1e-6 * span, signal


def test_batch_population_equals_single_runs():
    """Catches per-simulation parameters or roads mixed up in a batch (plugin state rows, the
    road index): a population of 4 skyhook gains on 2 seeds equals each run alone to 1e-12."""
    vehicle = VehicleParams()
    config = rollout.RunConfig(duration=1.0, warmup=0.2)
    gains, seeds = np.array([500.0, 1500.0, 2500.0, 4000.0]), [0, 1, 0, 1]
    batch = native.run_batch(Skyhook(vehicle, c_sky=gains), config, vehicle, seeds=seeds, nthread=2)
    for i, (gain, seed) in enumerate(zip(gains, seeds)):
        alone = native.run(Skyhook(vehicle, c_sky=gain), dataclasses.replace(config, seed=seed), vehicle,
                           record=False)
        for key, value in alone.metrics.items():
            assert batch.metrics[key][i] == pytest.approx(value[0], rel=1e-12, abs=1e-300), key


def test_plain_mujoco_file_rolls_out_the_engines_car(tmp_path):
    """Catches a models/quarter_car.xml that is not a working car in plain MuJoCo (plugins not
    declared, a wrong config, the tire not reading the road): the file, with only its road
    numeric filled in, loaded by MjModel.from_xml_path and stepped by mujoco.rollout at a
    constant 1 A (nothing of regen_mj in the loop: ctrl is the coil current), gives the numpy
    engine's SMA, DTL and SWS RMS on the same road to 1e-9 (metrics computed here with numpy)."""
    config = rollout.RunConfig(duration=4.0, warmup=1.0, seed=2)
    road = rollout.make_road(config)
    text = model_path().read_text()
    data = " ".join(map(repr, [road.start, road.spacing, float(road.nx), 1.0, *road.heights.tolist()]))
    old = '<numeric name="road_profile" data="-50 100 2 1 0 0"/>'
    assert old in text
    path = tmp_path / "quarter_car.xml"
    path.write_text(text.replace(old, f'<numeric name="road_profile" data="{data}"/>'))

    mujoco.mj_loadPluginLibrary(regen_mj.plugin_library())  # what any MuJoCo user does
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[0] = road.height_at(0.0)  # zs on the road's height at x = 0, as the engines start
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, full))
    mujoco.mj_getState(m, d, state0, full)
    nsteps = config.nsteps
    control = np.zeros((1, nsteps, m.nu))
    control[:, :, 0] = 1.0  # elemrd ctrl: coil current [A]
    state, sensor = mujoco.rollout.rollout(m, mujoco.MjData(m), state0[None], control)
    qpos = np.concatenate([state0[None, 1:3], state[0, :-1, 1:3]])  # (zs, zs - zt) before each step
    zs, x = qpos[:, 0], qpos[:, 1]
    k = np.arange(nsteps)
    zr = np.interp(config.speed * k * config.dt, road.x, road.heights)
    accel_sensor = m.sensor_adr[m.sensor("body_accel").id] + 2
    sma = sensor[0, :, accel_sensor] - 9.81  # accelerometer z minus gravity = zs''
    skip = int(round(config.warmup / config.dt))
    ours = {"sma_rms": np.sqrt(np.mean(sma[skip:] ** 2)),
            "dtl_rms": np.sqrt(np.mean((200000.0 * (zs - x - zr))[skip:] ** 2)),
            "sws_rms": np.sqrt(np.mean(x[skip:] ** 2))}
    python = rollout.run(ConstantCurrent(1.0), config, VehicleParams(), record=False, road=road)
    for key, value in ours.items():
        assert value == pytest.approx(python.metrics[key][0], rel=1e-9), key


def test_batch_with_the_plugin_is_bit_identical_to_single_mjdata():
    """Catches plugin state kept outside mjData (a C static, the plugin object) or thread-unsafe
    code: 6 simulations with different currents and starting heights on Batch (2 threads) are
    bit-identical to stepping each in its own MjData."""
    config = rollout.RunConfig(duration=0.5, warmup=0.0)
    qc = native.build_native_quarter_car(VehicleParams(), [rollout.make_road(config)], 20.0, 5e-4, "current")
    m = qc.model
    nsim, nsteps = 6, 600
    currents = np.linspace(0.0, 1.5, nsim)
    z0 = np.linspace(-0.01, 0.01, nsim)
    batch = mujoco.batch.Batch(m, nsim, 2)
    batch.reset(keyframe=qc.keyframe)
    qpos, ctrl = batch.bind("qpos"), batch.bind("ctrl")
    qpos[:, qc.heave_qpos] = z0
    ctrl[:, qc.elemrd_actuator] = currents
    for _ in range(nsteps):
        batch.step()
    got_qpos, got_plugin = np.array(batch.bind("qpos")), np.array(batch.bind("plugin_state"))
    for i in range(nsim):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, qc.keyframe)
        d.qpos[qc.heave_qpos] = z0[i]
        d.ctrl[qc.elemrd_actuator] = currents[i]
        for _ in range(nsteps):
            mujoco.mj_step(m, d)
        assert np.array_equal(d.qpos, got_qpos[i]) and np.array_equal(d.plugin_state, got_plugin[i]), i


def test_bad_config_fails_at_compile_naming_the_key():
    """Catches a plugin that accepts a bad config and fails (or computes garbage) later: an
    unknown law, a negative C0 and a missing table each fail when the model is compiled, with the
    key in the message."""
    for key, value in (("law", "bogus"), ("c0", "-1"), ("yield_force", "0 1")):
        spec = mujoco.MjSpec.from_file(str(model_path()))
        elemrd = next(p for p in spec.plugins if p.name == "elemrd")
        elemrd.config = dict(elemrd.config, **{key: value})
        with pytest.raises(ValueError, match=key):
            spec.compile()


def _with_road(tmp_path, data: str, speed: str | None = None) -> Path:
    text = model_path().read_text()
    old = '<numeric name="road_profile" data="-50 100 2 1 0 0"/>'
    assert old in text
    text = text.replace(old, f'<numeric name="road_profile" data="{data}"/>')
    if speed is not None:
        assert text.count('key="speed" value="20"') == 1
        text = text.replace('key="speed" value="20"', f'key="speed" value="{speed}"')
    path = tmp_path / "quarter_car.xml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("data, speed, match", [
    ("-50 100 2 1 nan 0", None, "height 0"), ("nan 100 2 1 0 0", None, "start"),
    ("-50 100 2 1 inf 0", None, "height 0"), ("-50 100 2 1 0 0", "-20", "speed"),
    ("-50 100 2 1 0 0", "0", "speed")])
def test_tire_refuses_a_road_it_cannot_drive_at_compile(tmp_path, data, speed, match):
    """Catches a tire plugin that compiled a NaN or infinite road (the first step's NaN made
    MuJoCo reset the data; inf ran silently at the force clamp) or a car driving backwards
    (negative speed ran the road in reverse, beyond its start)."""
    mujoco.mj_loadPluginLibrary(regen_mj.plugin_library())
    with pytest.raises(ValueError, match=match):
        mujoco.MjModel.from_xml_path(str(_with_road(tmp_path, data, speed)))


def test_tire_holds_the_road_end_heights_beyond_its_ends(tmp_path):
    """Catches the tire extrapolating past the road's ends (a 1 m ramp to 0.1 m, driven for 40 m,
    lifted the body to 4 m): beyond its end the road holds its last height, so the body (at 0 A,
    lightly damped) oscillates about 0.1 m above where it started and never far from it."""
    mujoco.mj_loadPluginLibrary(regen_mj.plugin_library())
    m = mujoco.MjModel.from_xml_path(str(_with_road(tmp_path, "0 1 2 1 0 0.1")))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    start = d.qpos[0]
    heave = []
    for _ in range(int(round(6.0 / m.opt.timestep))):
        mujoco.mj_step(m, d)
        heave.append(d.qpos[0] - start)
    heave = np.array(heave)
    assert heave.max() < 0.3
    assert heave[len(heave) * 2 // 3:].mean() == pytest.approx(0.1, abs=0.01)


def test_library_built_for_another_mujoco_is_refused(monkeypatch):
    """Catches a plugin library loaded into a mujoco it was not compiled for (an ABI mismatch
    that would crash or miscompute): load() raises ServiceError naming both versions."""
    from regen_mj import plugin

    monkeypatch.setattr(plugin, "_loaded", None)
    monkeypatch.setattr(plugin, "built_against", lambda: "0.0.1")
    with pytest.raises(ServiceError, match=r"built against mujoco 0\.0\.1 but mujoco " + mujoco.__version__):
        plugin.load()
    assert Path(regen_mj.plugin_library()).is_file()


def test_corner_file_declares_a_working_elemrd():
    """Catches models/corner.xml (the full car's corner) without a working native ELEMRD: loaded
    alone in plain MuJoCo, ctrl = 1 A at 0.3 m/s gives the numpy law's force; and the full-car
    builder still turns it into the force motor its engine drives (no plugin left)."""
    from regen_mj.full_car import build_full_car

    m = mujoco.MjModel.from_xml_path(str(model_path("corner.xml")))
    d = mujoco.MjData(m)
    d.ctrl[m.actuator("elemrd").id], d.qvel[0] = 1.0, 0.3
    mujoco.mj_forward(m, d)
    law = Elemrd(VehicleParams().elemrd)
    assert d.actuator_force[m.actuator("elemrd").id] == pytest.approx(float(law.force(0.0, 0.3, law.yield_force(1.0))),
                                                                      rel=1e-12)
    full = build_full_car().model
    assert full.nplugin == 0 and np.all(full.actuator_plugin == -1)


def test_the_python_side_reads_the_plugins_own_layout():
    """Catches a state offset typed twice drifting from elemrd.c: the compiled plugin's state size
    per ELEMRD is the exported NSTATE (plus NENERGY with the self-powered loop), the energy block's
    term and signal counts are energy.py's, and the laws Python accepts are the ones C parses."""
    from regen_mj import energy
    from regen_mj.params import load_vehicle
    from regen_mj.plugin import law_names, layout
    from regen_mj.plugin.laws import NATIVE_LAWS, NPARAM

    table = layout()
    assert len(energy.TERMS) == table["NTERM"] and len(energy.SIGNALS) == table["NSIGNAL"]
    assert NATIVE_LAWS == law_names() and len(NATIVE_LAWS) == table["NLAW"] and NPARAM == table["NPARAM"]
    road = rollout.make_road(rollout.RunConfig(duration=2.0))
    for vehicle, size in ((default_vehicle(), native.NSTATE), (load_vehicle("self-powered"), native.NSTATE + native.NENERGY)):
        model = native.build_native_quarter_car(vehicle, [road], 20.0, 5e-4, "passive").model
        elemrd = next(i for i in range(model.nplugin) if model.plugin_statenum[i] not in (0,) and
                      mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PLUGIN, i) == "elemrd")
        assert model.plugin_statenum[elemrd] == size
