"""The native engine: closed-loop rollouts of the quarter car and the full car with no Python
between physics steps.

The ELEMRD law, its dynamics, the standard control laws with the clipping layer (plugin
``regen_mj.elemrd``) and the tire reading the road (plugin ``regen_mj.tire``) all run inside
MuJoCo (regen_mj/plugin/elemrd.c), so a run is a plain `mujoco.rollout` call over the whole
population: the road profiles are a numeric field of the model, each simulation's law parameters
and road index sit in its plugin state (part of the initial state), and nothing is written per
step. The full car carries one pair of plugins a corner. A self-powered vehicle's loop
(`regen_mj.energy`) runs in the ELEMRD plugin too; its accounts are read from the plugin's
states after the last step (`_energy_accounts`). The state is recorded every step; the
metrics are then computed from it with the numpy engine's own signal and metric code
(`regen_mj.rollout.strut_signals`, `Corners.metrics`), in the same blocks, so the two engines
report the same numbers (docs/native.md: how closely, and why not bit for bit). After every
rollout call MuJoCo's verdicts are read (`_check_warnings`): a diverged run raises SimulationError.

`run` and `run_batch` take the same arguments and return the same `Rollout` as their numpy
counterparts in `regen_mj.rollout`, `run_full_car` and `run_full_car_batch` as those of
`regen_mj.full_car_rollout`, for the controllers that have a native law (`native_law`,
`corner_laws`). All four call `simulate`, the native half of the one engine loop.
"""

from __future__ import annotations

import math
import os
import threading
from typing import Callable, Sequence

import mujoco
import mujoco.rollout
import numpy as np

from .comfort import ComfortAccumulator
from .control import Controller
from .interrupts import blocked
from .errors import SimulationError
from .full_car import CORNERS, FullCarModel, FullCarParams, build_full_car
from .full_car_rollout import FullCarCorners
from .metrics import REGIME_KEYS, MetricAccumulator
from .model import QuarterCarModel, build_quarter_car
from .params import ParameterError, VehicleParams, default_vehicle
from .plugin import layout
from .plugin.bounds import check_config
from .plugin.laws import NATIVE_LAWS, NPARAM, NativeLaw, native_name
from .road import RoadProfile, RoadStream
from .road_tracks import TwoTrackRoad
from .rollout import (BLOCK_STEPS, DIVERGENCE_ADVICE, LOG_SIGNALS, PROGRESS_MIN_STEPS, Block, Corners,
                      QuarterCarCorners, Rollout, RunConfig, TimeGrid, check_roads, make_road, road_heights,
                      strut_signals)
from .stability import WARNING_TEXT, quiet_mujoco_log
from .strut import StrutDrive
from .validate import batch_seeds

# Offsets in one ELEMRD actuator's plugin state, and the self-powered loop's block after the
# NSTATE block of an instance's one actuator (only with [elemrd.energy]): read from the compiled
# plugin's own table (`regen_mj.plugin.layout`, elemrd.c kLayout), never typed here.
_L = layout()
STATE_COMMAND, STATE_COIL, STATE_YIELD = _L["S_COMMAND"], _L["S_COIL"], _L["S_YIELD"]
STATE_GENERATOR, STATE_INTEGRAL, STATE_ACCEL = _L["S_GENERATOR"], _L["S_INTEGRAL"], _L["S_ACCEL"]
# step n's Kt (zs - x - zr), x and i^2 Ra
STATE_STEP_DTL, STATE_STEP_SWS, STATE_STEP_PLOAD = _L["S_STEP_DTL"], _L["S_STEP_SWS"], _L["S_STEP_PLOAD"]
STATE_SUM = _L["S_SUM"]  # the running metric sums, in this order:
SUMS = ("n", "sma2", "dtl2", "sws2", "pdis", "pgen", "pgen2", "preg", "preg2", "fa2", "fe2", "pcoil",
        "peak_sws", "peak_pgen", "peak_preg")
if _L["S_PEAK_PLOAD"] - STATE_SUM + 1 != len(SUMS):  # a sum added in C without its name here
    raise ImportError(f"regen_mj plugin: {_L['S_PEAK_PLOAD'] - STATE_SUM + 1} running sums, native.SUMS names "
                      f"{len(SUMS)}; reinstall regen-mj (pip install --force-reinstall .)")
STATE_BODY_ACCEL = _L["S_BODY_ACCEL"]  # qacc of each body joint in the last step
STATE_HYSTERESIS = _L["S_HYSTERESIS"]  # the Bouc-Wen w
STATE_WK = _L["S_WK"]  # the Wk filter's state, 2 a section
WK_SECTIONS = _L["MAXWK"]  # at most (comfort.wk_sos has 4)
STATE_WK_SUM2 = _L["S_WK_SUM2"]  # sum a_w^2, sum a_w^4, max |a_w| over the counted steps
STATE_COUNTS = _L["S_COUNT_SWS"]  # counted steps over the stroke limit, lifted off, saturated
# Steps an `mj_step` call without a log (plugin sums) covers at most: long, because every return
# to Python costs about 0.13 ms (measured: 64 simulations one call each against one rollout call
# of all 64), short enough for the bar and Ctrl-C (65 536 steps: about 0.15 s on a free core).
SEGMENT_STEPS = 256 * BLOCK_STEPS
NSTATE = _L["NSTATE"]  # one ELEMRD actuator's states without the self-powered loop
# The self-powered loop (after NSTATE): committed winding current, store energy, its Kahan carry
# and the last step's demand-met flag, their pending copies, step n's `energy.TERMS` and
# `energy.SIGNALS`, the terms' compensated sums and carries, the states before the first counted
# step, a flag that one was counted, and the lowest store voltage.
STATE_ENERGY = NSTATE
ENERGY_WINDING, ENERGY_STORE, ENERGY_CARRY, ENERGY_MET = _L["E_WINDING"], _L["E_STORE"], _L["E_CARRY"], _L["E_MET"]
ENERGY_TERMS, ENERGY_SIGNALS, ENERGY_SUMS = _L["E_TERM"], _L["E_SIGNAL"], _L["E_SUM"]
ENERGY_START, ENERGY_STARTED, ENERGY_STORE_LOW = _L["E_START"], _L["E_STARTED"], _L["E_STORE_LOW"]
NENERGY = _L["NENERGY"]
ENERGY_NTERM, ENERGY_NSIGNAL = _L["NTERM"], _L["NSIGNAL"]  # len(energy.TERMS), len(energy.SIGNALS)
ROAD_NUMERIC = "road_profile"
CHUNK_STEPS = 16 * BLOCK_STEPS  # steps per rollout call (bounded memory on long runs)
CHUNK_BYTES = 2**26  # and at most this much recorded state per call [bytes] (large batches, the full car)


def native_law(controller: Controller, nsim: int, dt: float) -> NativeLaw:
    """The plugin law equal to ``controller``, for ``nsim`` simulations: the controller's own
    `native_form` (`regen_mj.plugin.laws`), taken after ``controller.reset(nsim, dt)`` so the
    plugin computes the desired force with the same operands. Raises ParameterError for a
    controller without one (a Python controller or policy, a sensed one, an ideal active one).
    """
    if native_name(controller) is None:
        what = getattr(controller, "name", type(controller).__name__)
        raise ParameterError(
            f"controller {what!r} has no native law (accepted: constant-current, passive, skyhook, "
            "groundhook, hybrid, lqr, lqr-paper, pid, not active=True); a Python controller of the "
            "current runs on the plugin through native.run / run_batch (PluginPlant)")
    law = controller.native_form(nsim, dt)  # type: ignore[attr-defined]
    if law.name not in NATIVE_LAWS or law.params.shape != (nsim, NPARAM):
        raise ValueError(f"{type(controller).__name__}.native_form gave law {law.name!r} with operands "
                         f"{law.params.shape}; the plugin takes one of {NATIVE_LAWS} with ({nsim}, {NPARAM})")
    return law


def first_metric_step(config: RunConfig) -> int:
    """The first step the metrics count (as `regen_mj.rollout`: t >= warmup)."""
    return int(math.ceil(config.warmup / config.dt - 1e-9))


def road_numeric(roads: Sequence[RoadProfile]) -> np.ndarray:
    """The tire plugin's road field: [start, spacing, nx, nroads, heights (nroads x nx)]."""
    first = roads[0]
    if any(r.spacing != first.spacing or r.start != first.start or r.nx != first.nx for r in roads):
        raise ParameterError("batched roads must share spacing, start and length")
    heights = np.stack([r.heights for r in roads])
    return np.concatenate(([first.start, first.spacing, first.nx, len(roads)], heights.ravel()))


def _sized_road_numeric(spec: mujoco.MjSpec, name: str, data: np.ndarray) -> None:
    """Size the road numeric ``name`` for ``data`` with only its header written (MuJoCo pads the
    rest with zeros); `_fill_road` writes the heights into the compiled model. A whole road through
    the spec costs a Python float per sample (190 MB for a 3000 s run) and a second copy."""
    numeric = next(n for n in spec.numerics if n.name == name)
    numeric.data = data[:4].tolist()
    numeric.size = len(data)


def _fill_road(model: mujoco.MjModel, name: str, data: np.ndarray) -> None:
    """Write the road field ``data`` (`road_numeric`) into the compiled model's numeric ``name``."""
    index = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    adr = model.numeric_adr[index]
    model.numeric_data[adr:adr + len(data)] = data


def build_native_quarter_car(vehicle: VehicleParams, roads: Sequence[RoadProfile], speed: float,
                             timestep: float, law: str = "current", saturate: bool = True,
                             metric_start_step: int = 0, *, show_road: bool = True) -> QuarterCarModel:
    """The quarter car with both plugins configured: ``law``, the roads, and the first step the
    plugin's running metric sums count (the warm-up). ``show_road``: the heightfield draws the
    first road (a viewer, a log, a task's render); False draws a flat stand-in (the physics reads
    the numeric, never the heightfield) and saves its memory on long runs."""
    if law not in NATIVE_LAWS:
        raise ParameterError(f"law {law!r}: accepted are {', '.join(NATIVE_LAWS)}")
    data = road_numeric(roads)

    def edit(spec: mujoco.MjSpec) -> None:
        elemrd = next(p for p in spec.plugins if p.name == "elemrd")
        elemrd.config = dict(elemrd.config, law=law, saturate="1" if saturate else "0",
                             metric_start_step=str(int(metric_start_step)), **_summed_metric_config(vehicle, timestep))
        tire = next(p for p in spec.plugins if p.name == "tire")
        tire.config = dict(tire.config, speed=repr(float(speed)), road=ROAD_NUMERIC)
        _sized_road_numeric(spec, ROAD_NUMERIC, data)
        for plugin in (elemrd, tire):  # the plugins' own bounds, refused here in the same words
            check_config(plugin.config)

    qcm = build_quarter_car(vehicle, road=roads[0] if show_road else None, timestep=timestep, engine="native",
                            edit=edit)
    _fill_road(qcm.model, ROAD_NUMERIC, data)
    return qcm


def _summed_metric_config(vehicle: VehicleParams, timestep: float) -> dict[str, str]:
    """The ELEMRD config keys of the metrics the plugin sums beyond the step signals: the Wk filter
    (`comfort.wk_sos` at ``timestep``; left out where Wk cannot be represented, dt >= 5 ms) and
    the regime fractions' bounds (the car's stroke limit [m] and static tire load [N])."""
    from .comfort import wk_sos

    keys = {"stroke_limit": repr(float(vehicle.car.stroke_limit)),
            "static_load": repr(float(vehicle.car.static_tire_load))}
    try:
        keys["wk_sos"] = " ".join(map(repr, wk_sos(timestep).ravel().tolist()))
    except ParameterError:
        pass  # the summed path asks for Wk and refuses such a dt itself (ComfortAccumulator)
    return keys


def build_native_full_car(params: FullCarParams, roads: Sequence[tuple[RoadProfile, RoadProfile]], speed: float,
                          timestep: float, laws: Sequence[NativeLaw], metric_start_step: int = 0,
                          rear_lag: float | None = None) -> FullCarModel:
    """The full car with every corner's plugins configured: corner c runs ``laws[c]`` (in `CORNERS`
    order), its tire reads track (left, right, left, right)[c] of the roads (the fronts ``rear_lag``
    [m], default the wheelbase, ahead of the rears); the heightfield shows the first road."""
    from .full_car import ROAD_NUMERIC as FULL_CAR_ROAD

    for law in laws:
        if law.name not in NATIVE_LAWS:  # "current": ctrl is the coil current (the tasks)
            raise ParameterError(f"law {law.name!r}: accepted are {', '.join(NATIVE_LAWS)}")
    lag = params.body.wheelbase if rear_lag is None else float(rear_lag)
    data = road_numeric([track for road in roads for track in road])  # road r: left 2r, right 2r + 1

    def edit(spec: mujoco.MjSpec) -> None:
        for c, corner in enumerate(CORNERS):
            elemrd = next(p for p in spec.plugins if p.name == f"{corner}_elemrd")
            elemrd.config = dict(elemrd.config, law=laws[c].name, saturate="1" if laws[c].saturate else "0",
                                 metric_start_step=str(int(metric_start_step)))
            tire = next(p for p in spec.plugins if p.name == f"{corner}_tire")
            tire.config = dict(tire.config, speed=repr(float(speed)),
                               offset=repr(float(lag if corner[0] == "f" else 0.0)))
            for plugin in (elemrd, tire):  # the plugins' own bounds, refused here in the same words
                check_config(plugin.config)
        _sized_road_numeric(spec, FULL_CAR_ROAD, data)

    fcm = build_full_car(params, left=roads[0][0], right=roads[0][1], timestep=timestep, engine="native",
                         edit=edit)
    _fill_road(fcm.model, FULL_CAR_ROAD, data)
    return fcm


_FULLPHYSICS_PARTS = ("mjSTATE_TIME", "mjSTATE_QPOS", "mjSTATE_QVEL", "mjSTATE_ACT", "mjSTATE_HISTORY",
                      "mjSTATE_PLUGIN", "mjSTATE_PLASTIC")  # mjSTATE_FULLPHYSICS, in bit order


def _state_offsets(model: mujoco.MjModel) -> dict[str, int]:
    """Column of each component in a mjSTATE_FULLPHYSICS row."""
    offsets, column = {}, 0
    for name in sorted(_FULLPHYSICS_PARTS, key=lambda n: getattr(mujoco.mjtState, n).value):
        offsets[name] = column
        column += mujoco.mj_stateSize(model, getattr(mujoco.mjtState, name).value)
    if column != mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value):
        raise RuntimeError("mjSTATE_FULLPHYSICS has parts this module does not know")  # a new mujoco
    return offsets


class _Layout:
    """Where a native model keeps what the engine reads: columns of a mjSTATE_FULLPHYSICS row
    (qpos, qvel, each corner's ELEMRD and tire plugin state) and each strut's force sensor."""

    def __init__(self, corners: Corners):
        model = corners.model
        offsets = _state_offsets(model)
        self.time = offsets["mjSTATE_TIME"]
        self.qpos, self.qvel, plugin = offsets["mjSTATE_QPOS"], offsets["mjSTATE_QVEL"], offsets["mjSTATE_PLUGIN"]
        column = lambda actuator: plugin + int(model.plugin_stateadr[model.actuator_plugin[actuator]])  # noqa: E731
        self.elemrd = np.array([column(a) for a in corners.elemrd_actuator])  # (ncorner,)
        self.tire = np.array([column(a) for a in corners.tire_actuator])
        sensors = {int(model.sensor_objid[s]): int(model.sensor_adr[s]) for s in range(model.nsensor)
                   if model.sensor_type[s] == mujoco.mjtSensor.mjSENS_ACTUATORFRC}
        missing = [int(a) for a in corners.elemrd_actuator if int(a) not in sensors]
        if missing:
            raise ParameterError(f"native model: actuators {missing} have no actuatorfrc sensor")
        self.force_sensor = np.array([sensors[int(a)] for a in corners.elemrd_actuator])
        self.nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS.value)

    def initial(self, corners: Corners, roads: Sequence[tuple], road_index: np.ndarray,
                laws: Sequence[NativeLaw]) -> np.ndarray:
        """The initial state rows (nsim, nstate): the keyframe, the vehicle's start (as the python
        engine's, `Corners.start`), each corner's law parameters and road index in its plugin states."""
        model = corners.model
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, corners.keyframe)
        full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
        row = np.empty(self.nstate)
        mujoco.mj_getState(model, data, row, full)
        state = np.tile(row, (len(road_index), 1))
        corners.start(state[:, self.qpos:self.qpos + model.nq], state[:, self.qvel:self.qvel + model.nv],
                      corners.initial_road(roads, road_index))
        ntracks = len(roads[0])
        for c in range(corners.ncorner):
            state[:, self.elemrd[c]:self.elemrd[c] + NPARAM] = laws[c].params
            state[:, self.tire[c]] = road_index * ntracks + corners.road_track[c]
        return state


def corner_laws(controller: Controller, ncorner: int, nsim: int, dt: float) -> list[NativeLaw]:
    """The plugin law of every corner (`native_law`), each with (nsim, NPARAM) parameters: one
    controller for all ncorner nsim struts (corner-major), or `AxleControllers` (front: the first
    half of the corners, rear: the second), as the python engine hands them the struts."""
    from .full_car_rollout import AxleControllers

    if isinstance(controller, AxleControllers):
        half = ncorner // 2
        parts = [(native_law(controller.front, half * nsim, dt), half),
                 (native_law(controller.rear, half * nsim, dt), half)]
    else:
        parts = [(native_law(controller, ncorner * nsim, dt), ncorner)]
    laws = []
    for law, count in parts:
        for c in range(count):
            laws.append(law.rows(c * nsim, (c + 1) * nsim))
    return laws


def _warnings(datas) -> np.ndarray:
    """MuJoCo's warning counters summed over the rollout's thread datas, (mjNWARNING,)."""
    return np.sum([d.warning.number for d in datas], axis=0).astype(np.int64)


def _check_warnings(before: np.ndarray, datas, corners: Corners, layout: _Layout, out: np.ndarray,
                    state0: np.ndarray, start: int, dt: float, which: str | None = None) -> None:
    """SimulationError if MuJoCo found a simulation bad during the last rollout call (the python
    engine's `WarningWatch`, for `mujoco.rollout`).

    Two signs, because rollout shares each thread's data among simulations and clears its warning
    counters when it starts the next one: the counters (``before`` -> now) tell only about the last
    simulation each thread ran; a recorded time off the step grid tells about every one (MuJoCo
    answers NaN, Inf or huge qpos, qvel or qacc by resetting the data, time included). ``out`` is
    the call's recorded states (nsim, n, nstate), ``state0`` its initial ones; ``which`` names the
    simulation in the message (default: from ``out``'s rows)."""
    nsim, n = out.shape[:2]
    expected = (start + 1 + np.arange(n)) * dt
    off = ~(np.abs(out[:, :, layout.time] - expected) <= 0.5 * dt)  # (nsim, n); NaN counts as off
    sims = np.nonzero(off.any(axis=1))[0]
    risen = np.nonzero(_warnings(datas) > before)[0]
    if not len(risen) and not len(sims):
        return
    if len(risen):
        what = WARNING_TEXT.get(int(risen[0]), f"warning {int(risen[0])}")
    else:
        what = ("NaN, Inf or huge value in the positions, velocities or accelerations: the simulation is "
                "unstable (the simulation was reset)")
    sim = int(sims[0]) if len(sims) else 0
    if which is None:
        which = "" if nsim == 1 else (f" in simulation {sim} ({len(sims)} of {nsim} affected)" if len(sims)
                                      else f" in one of {nsim} simulations")
    # The python engine's block (BLOCK_STEPS) in which it happened, and the state at its start.
    j = int(np.argmax(off[sim])) if off[sim].any() else 0
    lo = (j // BLOCK_STEPS) * BLOCK_STEPS
    hi = min(lo + BLOCK_STEPS, n)
    row = state0[sim] if lo == 0 else out[sim, lo - 1]
    q = layout.qpos + np.array([*corners.body_qpos, *corners.suspension_qpos])
    v = layout.qvel + np.array([*corners.body_dof, *corners.suspension_dof])
    qvel = np.abs(out[sim, lo:max(j, lo + 1), layout.qvel:layout.qvel + corners.model.nv])
    from .rollout import _state_text

    state = _state_text(corners.state_names, row[q], row[v], qvel)
    t_start, t_end = (start + lo) * dt, (start + hi) * dt
    raise SimulationError(
        f"MuJoCo warned{which} between t = {t_start:.6g} and {t_end:.6g} s: {what} (MuJoCo then "
        f"resets what it found, so the numbers after it would be meaningless); state at t = "
        f"{t_start:.6g} s: {state}; {DIVERGENCE_ADVICE}")


def _energy_accounts(corners: Corners, layout: _Layout, final: np.ndarray, config: RunConfig,
                     nsim: int) -> dict[str, np.ndarray]:
    """The self-powered loop's accounts (`regen_mj.energy.vehicle_accounts`: per corner and the car's
    on the full car) from the plugin's states after the last step, ``final`` (nsim, nstate): the
    sums and states the C loop kept, put into an `EnergyChain`, whose `result` does the rest."""
    from .energy import EnergyChain, vehicle_accounts

    nc = corners.ncorner
    columns = (layout.elemrd + STATE_ENERGY)[:, None] + np.arange(NENERGY)  # (ncorner, NENERGY)
    block = final[:, columns].transpose(1, 0, 2).reshape(nc * nsim, NENERGY)  # corner-major struts
    coil = final[:, layout.elemrd + STATE_COIL].T.reshape(-1)
    started = bool(block[0, ENERGY_STARTED])
    chain = EnergyChain(corners.strut_vehicle.elemrd, nc * nsim, config.dt)
    chain.restore(store_energy=block[:, ENERGY_STORE], store_carry=block[:, ENERGY_CARRY],
                  winding_current=block[:, ENERGY_WINDING], sums=block[:, ENERGY_SUMS:ENERGY_SUMS + ENERGY_NTERM].T,
                  start=tuple(block[:, ENERGY_START + k] for k in range(4)) if started else None,
                  store_low=block[:, ENERGY_STORE_LOW] if started else None, coil_end=coil if started else None,
                  steps=config.nsteps, account_start=config.first_metric_step)
    distance = config.speed * (config.nsteps - config.first_metric_step) * config.dt
    return vehicle_accounts(chain, nc, nsim, distance)


@quiet_mujoco_log()
def simulate(corners: Corners, controller: Controller, config: RunConfig, roads: Sequence[tuple],
             road_index: np.ndarray, seeds: list[int], record: bool, nthread: int | None,
             sink: Callable[[Block], None] | None = None, *, sums_only: bool = False,
             progress: bool | None = None) -> Rollout:
    """The closed loop of the vehicle ``corners`` (a native model: `build_native_quarter_car`,
    `build_native_full_car`) in `mujoco.rollout`; ``roads``, ``road_index`` as
    `regen_mj.rollout.simulate` (whole profiles: the model holds them).

    The state is recorded every step and every metric computed from it with the python engine's
    own code (`regen_mj.rollout.strut_signals`, `Corners.metrics`), in the same blocks.
    ``sums_only`` (no log, one corner: tuning, the benchmark, a run without a log): the plugin's
    own running sums, with the Wk comfort metrics and the regime fractions from the recorded step
    signals (`_simulate_sums`)."""
    model = corners.model
    nsim, dt, u = len(road_index), config.dt, config.speed
    nc = corners.ncorner
    laws = corner_laws(controller, nc, nsim, dt)
    # the python engine's ELEMRD timestep check, and its ELEMRD (None for a force output)
    elemrd = StrutDrive(corners.strut_vehicle, controller.output, 1, dt).elemrd
    corners.check_timestep(dt, controller, elemrd)
    check_roads(corners, roads, config)
    inductive = elemrd is not None and elemrd.inductive
    hysteretic = elemrd is not None and elemrd.hysteretic
    self_powered = elemrd is not None and elemrd.self_powered  # the loop's accounts and signals
    nsteps = config.nsteps
    layout = _Layout(corners)
    state = layout.initial(corners, roads, road_index, laws)

    if nthread is None:
        nthread = os.cpu_count() or 1
    nthread = max(1, min(nthread, nsim))
    from .progress import Progress  # per chunk: a bar on a terminal, plain lines elsewhere

    bar = Progress("run", nsteps, unit="steps", enabled=progress if (
        progress is not None or nsteps >= PROGRESS_MIN_STEPS) else False)
    if sums_only:
        if nc != 1:
            bar.close()
            raise ParameterError("sums_only: the plugin's running sums serve one corner only")
        return _simulate_sums(corners, layout, controller, config, state, seeds, nthread, bar, self_powered)

    first = config.first_metric_step
    metrics = corners.metrics(nsim, dt)
    force_limit = np.repeat(model.actuator_forcerange[corners.elemrd_actuator, 1], nsim)  # MuJoCo clamps there
    if nc == 1:
        force_limit = float(force_limit[0])
    logs: dict[str, list[np.ndarray]] = {}
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    # A whole number of blocks a call, so the blocks (and hence the sums) do not depend on it.
    fit = CHUNK_BYTES // (8 * nsim * state.shape[1]) // BLOCK_STEPS * BLOCK_STEPS
    chunk = min(CHUNK_STEPS, nsteps, max(BLOCK_STEPS, fit))
    before = np.empty((chunk, nsim, state.shape[1]))  # the state at the start of each step
    out_state = out_sensor = np.empty(0)
    time = np.arange(nsteps) * dt if record else TimeGrid(nsteps, dt)
    mocap0 = mujoco.MjData(model).mocap_pos.copy()
    q_body, q_susp = layout.qpos + corners.body_qpos, layout.qpos + corners.suspension_qpos
    v_susp = layout.qvel + corners.suspension_dof
    e_accel, e_coil = layout.elemrd + STATE_ACCEL, layout.elemrd + STATE_COIL
    e_yield, e_gen = layout.elemrd + STATE_YIELD, layout.elemrd + STATE_GENERATOR
    e_hyst = layout.elemrd + STATE_HYSTERESIS
    body_accel = layout.elemrd[0] + STATE_BODY_ACCEL + np.arange(len(corners.body_qpos))
    if self_powered:
        from . import energy

        e_loop = layout.elemrd + STATE_ENERGY + ENERGY_SIGNALS  # step n's energy.SIGNALS, per corner
    log_names = LOG_SIGNALS + (energy.extra_signals(LOG_SIGNALS) if self_powered else ())

    with mujoco.rollout.Rollout(nthread=nthread if nsim > 1 else 0) as roller:
        for start in range(0, nsteps, chunk):
            n = min(chunk, nsteps - start)
            if out_state.shape[:2] != (nsim, n):  # contiguous outputs, written in place
                out_state = np.empty((nsim, n, state.shape[1]))
                out_sensor = np.empty((nsim, n, model.nsensordata))
            warned = _warnings(datas)
            roller.rollout(model, datas, state, None, nstep=n, state=out_state, sensordata=out_sensor)
            _check_warnings(warned, datas, corners, layout, out_state, state, start, dt)
            bar.update(n)
            after = out_state.transpose(1, 0, 2)  # (n, nsim, nstate): after each step
            before[0] = state
            before[1:n] = after[:n - 1]
            state = after[n - 1].copy()  # a copy: the next call overwrites out_state
            if not np.all(np.isfinite(state[:, layout.qpos:layout.qpos + model.nq])):
                raise SimulationError(
                    f"simulation diverged before t = {(start + n) * dt:.6g} s (non-finite state): "
                    f"{DIVERGENCE_ADVICE} (dt now {dt} s)")
            force = corners.per_strut(out_sensor[:, :, layout.force_sensor].transpose(1, 0, 2))
            for lo in range(0, n, BLOCK_STEPS):  # the python engine's blocks (same sums)
                hi = min(lo + BLOCK_STEPS, n)
                k = np.arange(start + lo, start + hi)
                position = u * k * dt
                b0, b1 = before[lo:hi], after[lo:hi]
                f = force[lo:hi]
                signals = strut_signals(
                    corners, elemrd, zs=corners.body_point(b0[:, :, q_body]), x=corners.per_strut(b0[:, :, q_susp]),
                    v=corners.per_strut(b0[:, :, v_susp]), acceleration=corners.per_strut(b1[:, :, e_accel]),
                    road=road_heights(corners, roads, road_index, position), force=f,
                    coil_current=corners.per_strut(b1[:, :, e_coil]), yield_force=corners.per_strut(b1[:, :, e_yield]),
                    generator_current=corners.per_strut(b1[:, :, e_gen]) if inductive else None,
                    mr_shape=corners.per_strut(b1[:, :, e_hyst]) if hysteretic else None,
                    full=record or sink is not None, nsim=nsim)
                if self_powered:  # as the python engine: the loop's signals (power_load = Ra q2 / dt)
                    signals.update({name: corners.per_strut(b1[:, :, e_loop + k])
                                    for k, name in enumerate(energy.SIGNALS)})
                body = {}
                for j, name in enumerate(corners.body_names):
                    body[name] = b0[:, :, q_body[j]]
                    body[name + "_acc"] = b1[:, :, body_accel[j]]
                metrics.add(max(first - start - lo, 0), signals, body, np.abs(f) >= force_limit)
                if record or sink is not None:
                    named = corners.named_signals(signals, body, nsim)
                    if record:
                        for name in (log_names if corners.single else named):
                            logs.setdefault(name, []).append(np.array(named[name]))
                    if sink is not None:  # the python engine's Block: the carrier at x = u k dt (+ offset)
                        carrier = position + corners.carrier_offset if corners.carrier_offset else position
                        mocap = np.repeat(np.repeat(mocap0[None, None], hi - lo, axis=0), nsim, axis=1)
                        mocap[:, :, corners.carrier_mocap, 0] = carrier[:, None]
                        sink(Block(start=start + lo, time=k * dt, travel=carrier,
                                   qpos=b0[:, :, layout.qpos:layout.qpos + model.nq],
                                   qvel=b0[:, :, layout.qvel:layout.qvel + model.nv],
                                   signals=named, model=model, mocap_pos=mocap))
    bar.close()
    log = {name: np.concatenate(parts, axis=0) for name, parts in logs.items()} if record else None
    results = metrics.result()
    if self_powered:
        results.update(_energy_accounts(corners, layout, state, config, nsim))
    return Rollout(metrics=results, time=time, log=log, config=config, controller=controller.describe(),
                   seeds=seeds)


def _simulate(qcm: QuarterCarModel, controller: Controller, config: RunConfig,
              roads: Sequence[RoadProfile], road_index: np.ndarray, seeds: list[int], record: bool,
              nthread: int | None, sink: Callable[[Block], None] | None = None, *,
              sums_only: bool = False, progress: bool | None = None) -> Rollout:
    """`simulate` for the native quarter car ``qcm`` (`build_native_quarter_car`) on ``roads``
    (kept for callers that compile the model once, as the benchmark does)."""
    return simulate(QuarterCarCorners(qcm), controller, config, [(r,) for r in roads], road_index, seeds,
                    record, nthread, sink, sums_only=sums_only, progress=progress)


def _simulate_sums(corners: Corners, layout: _Layout, controller: Controller, config: RunConfig,
                   state: np.ndarray, seeds: list[int], nthread: int, bar, self_powered: bool = False) -> Rollout:
    """No log: every metric summed in the plugin (C: the step signals' sums and peaks, the Wk
    filter and its sums, the regime counts), nothing recorded. Each simulation runs on its own
    MjData in `mujoco.mj_step` calls of `SEGMENT_STEPS` (MuJoCo's C loop, the GIL released), on
    ``nthread`` Python threads; Python reads each simulation's final state once.

    The plugin sums step by step, so every number is independent of nsim, of the threads and of
    the segments (a batch split over processes gives the same bits)."""
    e = int(layout.elemrd[0])
    nsim, nsteps = state.shape[0], config.nsteps
    comfort = ComfortAccumulator(nsim, config.dt)  # refuses a dt Wk cannot represent (>= 5 ms)
    final = _step_all(corners, layout, state, nsteps, config.dt, nthread, bar)
    sums = {name: final[:, e + STATE_SUM + k] for k, name in enumerate(SUMS)}
    metrics = MetricAccumulator(nsim)
    metrics.n = int(sums["n"][0]) if nsim else 0
    for name in metrics.sums:
        metrics.sums[name] = sums[name].copy()
    for name in metrics.peaks:
        metrics.peaks[name] = sums["peak_" + name].copy()
    metrics.counts = {key: final[:, e + STATE_COUNTS + k].astype(np.int64) for k, key in enumerate(REGIME_KEYS)}
    comfort.n = metrics.n
    comfort.sum2, comfort.sum4, comfort.peak = (final[:, e + STATE_WK_SUM2 + k].copy() for k in range(3))
    if nsim and np.any(comfort.peak < 0):  # the plugin's mark of a model without config wk_sos
        raise ParameterError("the native model has no Wk filter (ELEMRD config wk_sos): build it with "
                             "build_native_quarter_car")
    accounts = _energy_accounts(corners, layout, final, config, nsim) if self_powered else {}
    return Rollout(metrics={**metrics.result(), **comfort.result(), **accounts}, time=np.arange(nsteps) * config.dt,
                   log=None, config=config, controller=controller.describe(), seeds=seeds)


def _warned(data: mujoco.MjData) -> bool:
    """True if any of MuJoCo's warning counters of ``data`` is set (the list of them as one array:
    building the 8 warning structs costs 0.25 ms, as much as 100 physics steps)."""
    return bool(data.warning.number.any())


def _step_all(corners: Corners, layout: _Layout, state: np.ndarray, nsteps: int, dt: float, nthread: int,
              bar) -> np.ndarray:
    """The final states (nsim, nstate) of ``nsteps`` steps from each row of ``state``, nothing
    recorded: simulation i starts on a reset MjData (as `mujoco.rollout` starts it: controls,
    mocap, warm start and warning counters cleared) and runs in `mujoco.mj_step` calls of
    `SEGMENT_STEPS`, on ``nthread`` threads taking simulations in turn. MuJoCo's verdicts
    (warnings, a non-finite state) are read after every call: SimulationError naming the
    simulation and, replayed with the state recorded (`_check_warnings`), the block."""
    model = corners.model
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS.value
    nsim, nstate = state.shape
    final = np.empty_like(state)
    expected_time = nsteps * dt
    order = iter(range(nsim))  # next(): atomic under the GIL
    done = [0] * max(nthread, 1)  # simulation-steps run, per worker
    failures: list[tuple[int, int, int, np.ndarray, str]] = []  # (sim, segment's first step, its steps, state, kind)
    stop = threading.Event()

    def work(worker: int, on_segment: Callable[[], None] | None = None) -> None:
        data = mujoco.MjData(model)
        start_row = np.empty(nstate)
        while not stop.is_set():
            i = next(order, None)
            if i is None:
                return
            mujoco.mj_resetData(model, data)
            mujoco.mj_setState(model, data, state[i], full)
            for start in range(0, nsteps, SEGMENT_STEPS):
                n = min(SEGMENT_STEPS, nsteps - start)
                mujoco.mj_getState(model, data, start_row, full)
                mujoco.mj_step(model, data, n)
                warned = _warned(data)
                if warned or not np.all(np.isfinite(data.qpos)):
                    failures.append((i, start, n, start_row.copy(), "warning" if warned else "nan"))
                    stop.set()
                    return
                done[worker] += n
                if on_segment is not None:
                    on_segment()
                if stop.is_set():
                    return
            mujoco.mj_getState(model, data, final[i], full)
            if not abs(final[i, layout.time] - expected_time) <= 0.5 * dt:  # a reset without a warning
                failures.append((i, 0, nsteps, state[i].copy(), "time"))
                stop.set()
                return

    def report() -> None:
        bar.set(sum(done) // max(nsim, 1))  # the bar counts steps of the whole batch

    with bar:
        # This thread is worker 0 (it also moves the bar); the others are Python threads.
        threads = [threading.Thread(target=work, args=(w,), daemon=True, name=f"regen_mj-native-{w}")
                   for w in range(1, min(nthread, nsim))]
        started: list[threading.Thread] = []
        try:
            # Held while the workers start (an interruption inside Thread.start left one that
            # nothing joined); one that arrived meanwhile raises as the block ends, which is inside
            # this try, so every started worker is joined below before the interruption goes on
            # (raised outside it, the exiting interpreter crashed under a worker still in mj_step:
            # SIGSEGV after "regen-mj: terminated", CI's sweep kill test).
            with blocked():
                for t in threads:
                    t.start()
                    started.append(t)
            work(0, report)
            for t in threads:
                while t.is_alive():  # joined in short waits: Ctrl-C reaches this thread
                    t.join(0.05)
                    report()
        finally:
            stop.set()  # Ctrl-C or an error: the workers stop after their current call
            for t in started:
                t.join()
        report()
    if failures:
        _raise_failure(corners, layout, min(failures, key=lambda f: f[0]), nsim, dt)
    return final


def _raise_failure(corners: Corners, layout: _Layout, failure: tuple[int, int, int, np.ndarray, str], nsim: int,
                   dt: float) -> None:
    """SimulationError for simulation ``failure[0]``, whose ``failure[2]`` steps from step
    ``failure[1]`` (state ``failure[3]``) went bad: the segment replayed by `mujoco.rollout` with
    its states recorded, read by `_check_warnings` (the recorded path's message: block, state,
    advice)."""
    sim, start, n, row, kind = failure
    where = "" if nsim == 1 else f" in simulation {sim}"
    if kind == "warning":
        data = mujoco.MjData(corners.model)
        rows = row[None].copy()
        out, _ = mujoco.rollout.rollout(corners.model, data, rows, None, nstep=n)
        _check_warnings(np.zeros(len(data.warning), dtype=np.int64), [data], corners, layout, out, rows, start, dt,
                        which=where)
    if kind == "time":
        raise SimulationError(f"MuJoCo reset the simulation{where} (its time went back): NaN, Inf or huge value "
                              f"in the positions, velocities or accelerations: the simulation is unstable; "
                              f"{DIVERGENCE_ADVICE}")
    raise SimulationError(
        f"simulation diverged{where} before t = {(start + n) * dt:.6g} s (non-finite state): "
        f"{DIVERGENCE_ADVICE} (dt now {dt} s)")


class PluginPlant:
    """The ELEMRD's physics in the plugin for the Python closed loop (`regen_mj.rollout.simulate`'s
    ``plant``): a Python controller or a policy writes the coil current into ctrl (the plugin's
    ``current`` law), the plugin steps the damper and its states, the tire reads the road, and the
    strut's states and applied force are read back here after each step, per strut corner-major."""

    def __init__(self, corners: Corners):
        model = corners.model
        adr = lambda actuator: int(model.plugin_stateadr[model.actuator_plugin[actuator]])  # noqa: E731
        self.corners = corners
        self.elemrd = np.array([adr(a) for a in corners.elemrd_actuator])  # (ncorner,) in plugin_state
        self.tire = np.array([adr(a) for a in corners.tire_actuator])
        self.actuator = np.asarray(corners.elemrd_actuator)

    def start(self, stepper, road_index: np.ndarray, ntracks: int) -> None:
        """Each corner's tire on its simulation's road (the laws' operands stay 0: law current)."""
        for c in range(self.corners.ncorner):
            stepper.plugin_state[:, self.tire[c]] = road_index * ntracks + self.corners.road_track[c]

    def _strut(self, stepper, offset: int) -> np.ndarray:
        return stepper.plugin_state[:, self.elemrd + offset].T.reshape(-1)  # (ncorner nsim,) corner-major

    def read(self, stepper, j: int, *, force, current, yield_force, generator, hysteresis, energy) -> None:
        """Row ``j`` of the loop's block buffers: step n's applied force [N], coil current [A],
        yield force [N], and where present the generator current [A], Bouc-Wen w and the
        self-powered loop's signals (`regen_mj.energy.SIGNALS`)."""
        force[j] = stepper.actuator_force[:, self.actuator].T.reshape(-1)
        current[j] = self._strut(stepper, STATE_COIL)
        yield_force[j] = self._strut(stepper, STATE_YIELD)
        if generator is not None:
            generator[j] = self._strut(stepper, STATE_GENERATOR)
        if hysteresis is not None:
            hysteresis[j] = self._strut(stepper, STATE_HYSTERESIS)
        if energy is not None:
            columns = (self.elemrd + STATE_ENERGY + ENERGY_SIGNALS)[:, None] + np.arange(ENERGY_NSIGNAL)
            energy[j] = stepper.plugin_state[:, columns].transpose(2, 1, 0).reshape(ENERGY_NSIGNAL, -1)

    def accounts(self, stepper, config: RunConfig, nsim: int) -> dict[str, np.ndarray]:
        """The self-powered loop's accounts from the plugin's states after the last step."""
        return _energy_accounts(self.corners, self, np.array(stepper.plugin_state), config, nsim)


def _loop(corners: Corners, stepper, controller: Controller, config: RunConfig, roads: Sequence[tuple],
          road_index: np.ndarray, seeds: list[int], record: bool, progress: bool | None,
          sink: Callable[[Block], None] | None) -> Rollout:
    """A Python controller of the coil current on the native model (`PluginPlant`)."""
    from .rollout import simulate as python_loop

    return python_loop(corners, stepper, controller, config, roads, road_index, seeds, record, progress, sink,
                       plant=PluginPlant(corners))


def _refuse_force_output(controller: Controller) -> None:
    if controller.output != "current":
        what = getattr(controller, "name", type(controller).__name__)
        raise ParameterError(
            f"controller {what!r} has no native law and outputs a force (an ideal actuator, no ELEMRD): "
            "it runs on engine 'python'")


def run(controller: Controller, config: RunConfig | None = None, vehicle: VehicleParams | None = None,
        *, record: bool = True, road: RoadProfile | None = None,
        sink: Callable[[Block], None] | None = None, progress: bool | None = None) -> Rollout:
    """One rollout on the native engine; arguments and result as `regen_mj.rollout.run`
    (``sink`` gets the same `Block` of steps, after each chunk of rollout). A shipped law runs in
    the plugin; any other controller of the coil current runs in Python, writing the current into
    ctrl (`PluginPlant`). Raises ParameterError for a force output without a native law.
    """
    config = config or RunConfig()
    vehicle = vehicle or default_vehicle()
    profile = road if road is not None else make_road(config)
    if isinstance(profile, RoadStream):
        profile = profile.profile()
    if native_name(controller) is None:
        _refuse_force_output(controller)
        qcm = build_native_quarter_car(vehicle, [profile], config.speed, config.dt, "current", True,
                                       config.first_metric_step, show_road=sink is not None)
        from .rollout import SingleStepper

        return _loop(QuarterCarCorners(qcm), SingleStepper(qcm), controller, config, [(profile,)],
                     np.zeros(1, dtype=np.int64), [config.seed], record, progress, sink)
    law = native_law(controller, 1, config.dt)
    qcm = build_native_quarter_car(vehicle, [profile], config.speed, config.dt, law.name, law.saturate,
                                   config.first_metric_step, show_road=sink is not None)
    # No log and no sink: the metrics summed in the plugin (C), Python once a chunk (issue 11's
    # single-run speed); the numbers equal the recorded path's to about 1e-13 (docs/native.md).
    return _simulate(qcm, controller, config, [profile], np.zeros(1, dtype=np.int64), [config.seed],
                     record, 0, sink, progress=progress, sums_only=not record and sink is None)


def run_batch(controller: Controller, config: RunConfig | None = None,
              vehicle: VehicleParams | None = None, *, seeds: Sequence[int] | None = None,
              nsim: int | None = None, nthread: int | None = None, record: bool = False,
              progress: bool | None = None, plugin_sums: bool = False,
              sink: Callable[[Block], None] | None = None) -> Rollout:
    """Many rollouts in one `mujoco.rollout` call; arguments and result as `regen_mj.rollout.run_batch`.

    Simulation i drives on the road of ``seeds[i]`` (common random roads: equal seeds share one
    profile, stored once in the model); controller parameters may be arrays of length nsim.
    ``plugin_sums`` (no log; what tuning uses): the metrics from the plugin's running sums (C,
    summed step by step: within about 1e-13 relative of the numpy engine's pairwise sums), the
    comfort metrics and regime fractions from the recorded step signals; Python touches each
    chunk of steps once instead of every 256-step block's dozen signals. ``sink`` gets every
    `Block` of steps, after each chunk of rollout (not with ``plugin_sums``).
    """
    if plugin_sums and (record or sink is not None):
        raise ParameterError("run_batch: plugin_sums gives no log (record must be False, sink None)")
    config = config or RunConfig()
    vehicle = vehicle or default_vehicle()
    seeds, unique, road_index = batch_seeds(seeds, nsim, config.seed)
    roads = [make_road(config, seed) for seed in unique]
    if native_name(controller) is None:  # a Python controller: the loop on the plugin (PluginPlant)
        _refuse_force_output(controller)
        qcm = build_native_quarter_car(vehicle, roads, config.speed, config.dt, "current", True,
                                       config.first_metric_step, show_road=sink is not None)
        from .rollout import BatchStepper

        threads = 0 if nthread is None else nthread  # Batch: 0 is all cores
        return _loop(QuarterCarCorners(qcm), BatchStepper(qcm, len(seeds), threads), controller, config,
                     [(r,) for r in roads], road_index, seeds, record, progress, sink)
    law = native_law(controller, len(seeds), config.dt)
    qcm = build_native_quarter_car(vehicle, roads, config.speed, config.dt, law.name, law.saturate,
                                   config.first_metric_step, show_road=sink is not None)
    return _simulate(qcm, controller, config, roads, road_index, seeds, record, nthread, sink, progress=progress,
                     sums_only=plugin_sums)


def _full_car_native(controller, config, params, tracks: Sequence, road_index, seeds, record, nthread, sink,
                     progress, rear_lag) -> Rollout:
    roads = [(t.left, t.right) for t in (road.profiles() for road in tracks)]
    nsim = len(road_index)
    if native_name(controller) is None:  # a Python controller: the loop on the plugin (PluginPlant)
        from .rollout import BatchStepper, SingleStepper

        _refuse_force_output(controller)
        current = [NativeLaw.of("current", 1)] * len(CORNERS)
        fcm = build_native_full_car(params, roads, config.speed, config.dt, current, config.first_metric_step,
                                    rear_lag)
        stepper = SingleStepper(fcm) if nsim == 1 and not nthread else BatchStepper(fcm, nsim, nthread or 0)
        return _loop(FullCarCorners(fcm, rear_lag), stepper, controller, config, roads, road_index, seeds, record,
                     progress, sink)
    laws = corner_laws(controller, len(CORNERS), nsim, config.dt)
    fcm = build_native_full_car(params, roads, config.speed, config.dt, laws, config.first_metric_step, rear_lag)
    return simulate(FullCarCorners(fcm, rear_lag), controller, config, roads, road_index, seeds, record, nthread,
                    sink, progress=progress)


def run_full_car(controller: Controller | None = None, config: RunConfig | None = None,
                 params: FullCarParams | None = None, *, coherence: str = "iso", scenario: str = "iso",
                 road: TwoTrackRoad | None = None, rear_lag: float | None = None, record: bool = True,
                 progress: bool | None = None, sink: Callable[[Block], None] | None = None) -> Rollout:
    """One full-car rollout on the native engine: arguments and result as
    `regen_mj.full_car_rollout.run_full_car` (controller: one with a native law for every strut,
    or `AxleControllers` of two; default the passive dampers per axle)."""
    from .full_car import check_timestep, default_full_car
    from .full_car_rollout import make_track_streams, passive_controller

    config = config or RunConfig()
    params = params or default_full_car()
    check_timestep(config.dt, params)
    controller = controller if controller is not None else passive_controller(params)
    tracks = road if road is not None else make_track_streams(config, params, coherence=coherence, scenario=scenario)
    return _full_car_native(controller, config, params, [tracks], np.zeros(1, dtype=np.int64), [config.seed],
                            record, 0, sink, progress, rear_lag)


def run_full_car_batch(controller: Controller | None = None, config: RunConfig | None = None,
                       params: FullCarParams | None = None, *, seeds: Sequence[int] | None = None,
                       nsim: int | None = None, nthread: int | None = None, coherence: str = "iso",
                       scenario: str = "iso", rear_lag: float | None = None, record: bool = False,
                       progress: bool | None = None) -> Rollout:
    """Many full-car rollouts in one `mujoco.rollout` call; arguments and result as
    `regen_mj.full_car_rollout.run_full_car_batch` (controller options arrays of 4 nsim, corner-major)."""
    from .full_car import check_timestep, default_full_car
    from .full_car_rollout import make_track_streams, passive_controller

    config = config or RunConfig()
    params = params or default_full_car()
    check_timestep(config.dt, params)
    controller = controller if controller is not None else passive_controller(params)
    seeds, unique, road_index = batch_seeds(seeds, nsim, config.seed)
    tracks = [make_track_streams(config, params, coherence=coherence, scenario=scenario, seed=s) for s in unique]
    return _full_car_native(controller, config, params, tracks, road_index, seeds, record, nthread, None,
                            progress, rear_lag)
