"""Rollouts: one simulation on `mujoco.MjData`, or many on `mujoco.batch.Batch`, same code.

One loop (`simulate`) serves every vehicle: a vehicle is a `Corners` (N struts, each with its
slide, actuators, road track and the body point above it); the quarter car is
`QuarterCarCorners` (N = 1), the full car `regen_mj.full_car_rollout.FullCarCorners` (N = 4).
The native engine (`regen_mj.native.simulate`) runs the same `Corners` inside `mujoco.rollout`
and computes its signals and metrics with the same `strut_signals` and `Corners.metrics`.

This is the python engine: each physics step it reads the state, asks the controller for a
command, turns it into the strut force (ELEMRD law, or the ideal force of the passive damper),
writes it and the road height under the contact patch to ``ctrl``, and calls mj_step. Python ``mjcb_*`` callbacks are
not used: they are process-global and make `Batch` raise. The single path is the batch path with
nsim = 1 over an `MjData`, so both run the identical sequence of floating-point operations.

Signals are gathered in blocks of steps and reduced per block (running sums for the metrics),
so memory stays bounded on long runs unless a full log is requested.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields
from typing import Any, Callable, Sequence

import mujoco
import mujoco.batch
import numpy as np

from .control import Controller, Observation, RoadAhead
from .elemrd import Elemrd
from .model import QuarterCarModel, build_quarter_car
from .errors import SimulationError
from .params import ParameterError, VehicleParams, default_vehicle
from .metrics import MetricAccumulator
from .comfort import ComfortAccumulator
from .road import ROAD_MARGIN, RoadProfile, RoadSpec, RoadStream, profile_samples, road_stream
from .stability import WarningWatch, describe_values, quiet_mujoco_log, strut_damping_rate
from .strut import StrutDrive
from . import validate

BLOCK_STEPS = 256  # steps gathered before a reduction (small enough to stay in cache)
PROGRESS_MIN_STEPS = 200_000  # show progress for runs at least this long (regen_mj.progress)


@dataclass(frozen=True)
class RunConfig:
    """One rollout's settings. SI units."""

    speed: float = 20.0  # vehicle speed u [m/s]
    duration: float = 60.0  # simulated time [s]
    dt: float = 5e-4  # physics timestep [s]; see docs/elemrd.md for why not 1 ms
    warmup: float | None = None  # metrics skip t < warmup [s]; None: default_warmup(duration)
    seed: int = 0  # decides the road realisation
    road: RoadSpec = field(default_factory=RoadSpec)
    road_spacing: float | None = None  # profile sample spacing [m]; None: u dt (a sample a step)

    def __post_init__(self) -> None:
        for name in ("speed", "duration", "dt"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and not isinstance(value, bool)
                    and math.isfinite(value) and value > 0):
                raise ParameterError(f"{name} = {value!r}: accepted range is a finite number > 0")
            if value < sys.float_info.min:  # subnormal: a typo or an underflow (duration / dt overflowed)
                raise ParameterError(f"{name} = {value!r}: accepted range is a normal number > 0 (>= 2.2e-308)")
        if not isinstance(self.road, RoadSpec):
            raise ParameterError(f"road = {self.road!r}: accepted is a regen_mj.road.RoadSpec "
                                 "(e.g. RoadSpec(road_class='C'))")
        from .limits import MAX_SIM_STEPS  # the CLI's bound on one command's work

        steps = self.duration / self.dt
        if not steps <= MAX_SIM_STEPS:
            raise ParameterError(
                f"duration = {self.duration!r} s at dt = {self.dt!r} s is {steps:.3g} steps: accepted is at most "
                f"{MAX_SIM_STEPS:.0e} steps (regen_mj.limits.MAX_SIM_STEPS)")
        object.__setattr__(self, "warmup_is_default", self.warmup is None)
        if self.warmup is None:
            object.__setattr__(self, "warmup", default_warmup(self.duration))
        if not (isinstance(self.warmup, (int, float)) and not isinstance(self.warmup, bool)
                and 0 <= self.warmup < self.duration):
            raise ParameterError(
                f"warmup = {self.warmup!r} s: accepted range is 0 <= warmup < duration ({self.duration} s)"
            )
        if self.nsteps < 1:
            raise ParameterError(
                f"duration = {self.duration!r} s is shorter than one step (dt = {self.dt!r} s): "
                f"accepted range is duration >= dt")
        if self.nsteps - self.first_metric_step < 1:
            raise ParameterError(
                f"warmup = {self.warmup!r} s leaves no metric samples in a {self.duration!r} s run "
                f"of {self.nsteps} steps at dt = {self.dt!r} s: accepted range is 0 <= warmup <= "
                f"{(self.nsteps - 1) * self.dt!r} s (duration - dt)")
        if self.road_spacing is not None and not (
            isinstance(self.road_spacing, (int, float)) and not isinstance(self.road_spacing, bool)
            and sys.float_info.min <= self.road_spacing < math.inf
        ):
            raise ParameterError(f"road_spacing = {self.road_spacing!r}: accepted range is a normal number > 0 m")
        if not (isinstance(self.seed, (int, np.integer)) and not isinstance(self.seed, bool) and self.seed >= 0):
            raise ParameterError(f"seed = {self.seed!r}: accepted range is an integer >= 0")

    @property
    def nsteps(self) -> int:
        return int(round(self.duration / self.dt))

    @property
    def first_metric_step(self) -> int:
        """Index of the first step the metrics include (t >= warmup)."""
        return int(math.ceil(float(self.warmup or 0.0) / self.dt - 1e-9))  # set in __post_init__

    @property
    def profile_spacing(self) -> float:
        """Profile sample spacing [m]: ``road_spacing``, by default one sample per step (u dt).

        Fix it to compare timesteps on the same road (the road is drawn on this grid).
        """
        return self.road_spacing if self.road_spacing is not None else self.speed * self.dt

    def describe(self) -> dict[str, Any]:
        out = {k.name: getattr(self, k.name) for k in fields(self) if k.name != "road"}
        out["road"] = {k.name: getattr(self.road, k.name) for k in fields(self.road)}
        out["road"]["band"] = list(self.road.band)
        return out


DEFAULT_WARMUP = 5.0  # [s] metrics skip this much of a run unless it is shorter than twice that


def default_warmup(duration: float) -> float:
    """The warm-up a run gets when none is asked for [s]: 5 s, or half the run if that is shorter
    (a 3 s run keeps its last 1.5 s for the metrics). The output says which was used."""
    return min(DEFAULT_WARMUP, 0.5 * float(duration))


def check_run_arguments(controller: Any, config: Any, vehicle: Any) -> None:
    """The common arguments of `run` and `run_batch`: a controller, a `RunConfig`, a
    `VehicleParams`, else a `ParameterError` naming the argument (`regen_mj.validate`'s wording)."""
    validate.controller(controller)
    validate.instance(config, RunConfig, "config")
    validate.instance(vehicle, VehicleParams, "vehicle")


def make_road_stream(config: RunConfig, seed: int | None = None) -> RoadStream:
    """The road of a run, streamed (memory independent of the duration): ``config.road`` from
    x = 0 to u T + margin, drawn from ``seed`` (`regen_mj.road.road_stream`; the spectral
    generator's band widened to cover the car's temporal band at ``config.speed``)."""
    rng = np.random.default_rng(config.seed if seed is None else seed)
    length = config.speed * config.duration + ROAD_MARGIN
    return road_stream(config.road, length, config.profile_spacing, rng, speed=config.speed)


def make_road(config: RunConfig, seed: int | None = None) -> RoadProfile:
    """The road a run drives on (`make_road_stream`), whole, as a `RoadProfile` (same heights).

    For the filtered generator this is `generate_profile`'s road for the same seed, bit for bit."""
    return make_road_stream(config, seed).profile()


LOG_SIGNALS = (
    "road_height",  # zr under the contact patch [m]
    "body_position",  # zs [m]
    "wheel_position",  # zt [m]
    "suspension_deflection",  # zs - zt [m]
    "suspension_velocity",  # v [m/s]
    "body_acceleration",  # zs'' [m/s^2]
    "dynamic_tire_load",  # Kt (zt - zr) [N]
    "coil_current",  # I_c, the MR coil current (after the driver) [A]
    "yield_force",  # y, the MR yield force [N]
    "force",  # F [N]
    "force_viscous",
    "force_mr",
    "force_em",
    "force_cogging",
    "emf",  # [V]
    "generator_current",  # [A]
    "power_generated",  # e i, the generator's total electrical power [W]
    "power_load",  # i^2 Ra [W]
    "power_copper",  # [W]
    "power_coil",  # [W]
    "power_dissipated",  # F v [W]
)


@dataclass(frozen=True)
class Block:
    """One block of consecutive steps, handed to a ``sink`` while the run goes.

    The arrays are the engine's reused buffers: read or copy them inside the call, do not keep them.
    """

    start: int  # index of the block's first step
    time: np.ndarray  # (n,) [s]
    travel: np.ndarray  # (n,) contact patch x along the road [m]
    qpos: np.ndarray  # (n, nsim, nq) before each step
    qvel: np.ndarray  # (n, nsim, nv) before each step
    signals: dict[str, np.ndarray]  # every LOG_SIGNALS entry, (n, nsim)
    # The compiled model that ran, and the mocap positions before each step (n, nsim, nmocap, 3)
    # [m], so a sink can pose every body with mj_kinematics (viewer, MCAP log).
    model: mujoco.MjModel | None = None
    mocap_pos: np.ndarray | None = None


class TimeGrid:
    """The step times k dt [s], k < nsteps, computed when read (a run without a log keeps no
    per-step array, so its memory does not grow with the duration). Slices and ``np.asarray``
    give exactly ``np.arange(nsteps) * dt``."""

    def __init__(self, nsteps: int, dt: float):
        self.nsteps, self.dt = int(nsteps), float(dt)

    def __len__(self) -> int:
        return self.nsteps

    def __getitem__(self, index):
        if isinstance(index, slice):
            return np.arange(*index.indices(self.nsteps)) * self.dt
        return np.asarray(self)[index]

    def __array__(self, dtype=None, copy=None):
        out = np.arange(self.nsteps) * self.dt
        return out if dtype is None else out.astype(dtype)

    @property
    def shape(self) -> tuple[int]:
        return (self.nsteps,)


@dataclass
class Rollout:
    """What a run returns. Batched: each metric is (nsim,), each log signal (nsteps, nsim)."""

    metrics: dict[str, np.ndarray]
    time: np.ndarray | TimeGrid  # (nsteps,) [s]; a `TimeGrid` (computed when read) without a log
    log: dict[str, np.ndarray] | None
    config: RunConfig
    controller: dict[str, Any]
    seeds: list[int]

    def metrics_of(self, sim: int = 0) -> dict[str, float]:
        return {k: float(v[sim]) for k, v in self.metrics.items()}

    def summary(self, sim: int = 0) -> dict[str, Any]:
        """JSON-ready: the metrics of one simulation plus the configuration that ran."""
        out: dict[str, Any] = self.metrics_of(sim)
        config = self.config.describe()
        config["seed"] = self.seeds[sim]
        out["config"] = config
        controller = dict(self.controller)
        for key, value in controller.items():
            if isinstance(value, list):
                controller[key] = value[sim]
        out["controller"] = controller
        out["warmup_skipped_s"] = self.config.warmup
        return out


class Stepper:
    """(nsim, ...) live arrays of the state and a step(); subclasses wrap MjData or Batch.

    Built from any compiled vehicle with ``.model`` and ``.keyframe`` (the quarter car's
    `QuarterCarModel`, the full car's `FullCarModel`), reset to that keyframe.
    """

    qpos: np.ndarray
    qvel: np.ndarray
    qacc: np.ndarray
    ctrl: np.ndarray
    mocap_pos: np.ndarray
    plugin_state: np.ndarray  # (nsim, npluginstate): the native model's plugin states
    actuator_force: np.ndarray  # (nsim, nu): the force MuJoCo applied in the last step [N]
    nsim: int

    def step(self) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def warning_counts(self) -> np.ndarray:  # pragma: no cover - interface
        """MuJoCo's warning counters, (nsim, mjNWARNING) [count]."""
        raise NotImplementedError


class SingleStepper(Stepper):
    def __init__(self, qcm: QuarterCarModel):
        self.model = qcm.model
        self.data = mujoco.MjData(qcm.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, qcm.keyframe)
        self.nsim = 1
        self.qpos = self.data.qpos[None, :]
        self.qvel = self.data.qvel[None, :]
        self.qacc = self.data.qacc[None, :]
        self.ctrl = self.data.ctrl[None, :]
        self.mocap_pos = self.data.mocap_pos[None, :, :]
        self.plugin_state = self.data.plugin_state[None, :]
        self.actuator_force = self.data.actuator_force[None, :]

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)

    def warning_counts(self) -> np.ndarray:
        return np.array([[w.number for w in self.data.warning]])


class BatchStepper(Stepper):
    def __init__(self, qcm: QuarterCarModel, nsim: int, nthread: int):
        self.batch = mujoco.batch.Batch(qcm.model, nsim, nthread)
        self.batch.reset(keyframe=qcm.keyframe)
        self.nsim = nsim
        self.qpos = self.batch.bind("qpos")
        self.qvel = self.batch.bind("qvel")
        self.qacc = self.batch.bind("qacc")
        self.ctrl = self.batch.bind("ctrl")
        self.mocap_pos = self.batch.bind("mocap_pos")
        self.plugin_state = self.batch.bind("plugin_state")
        self.actuator_force = self.batch.bind("actuator_force")

    def step(self) -> None:
        self.batch.step()

    def warning_counts(self) -> np.ndarray:
        return np.array(self.batch.warning[:, :, 1])  # [lastinfo, number] per warning


def _electrical(elemrd: Elemrd | None, x, v, yield_force, current, full: bool,
                generator_current=None, mr_shape=None) -> dict[str, np.ndarray]:
    """ELEMRD parts of a block: all of them for a log, else only what the metrics read.

    ``generator_current``: the logged state i [A] with winding inductance, None without (then
    i = ke(x) v / (Ra + R0)). ``mr_shape``: the Bouc-Wen state w (Fa = y w), None for Bingham."""
    if elemrd is None:
        zeros = np.zeros_like(v)
        return {name: zeros for name in (
            "force_viscous", "force_mr", "force_em", "force_cogging", "emf", "generator_current",
            "power_generated", "power_load", "power_copper", "power_coil",
        )}
    if not full:
        force_mr, force_em, power_load = elemrd.damping_parts(x, v, yield_force, generator_current, mr_shape)
        return {"force_mr": force_mr, "force_em": force_em, "power_load": power_load,
                "power_generated": force_em * v,  # e i = ke i v = Fe v
                "power_coil": elemrd.coil_power(current)}
    out = elemrd.evaluate(x, v, yield_force, current, generator_current, mr_shape)
    return {
        "force_viscous": out.force_viscous,
        "force_mr": out.force_mr,
        "force_em": out.force_em,
        "force_cogging": out.force_cogging,
        "emf": out.emf,
        "generator_current": out.generator_current,
        "power_generated": out.power_generated,
        "power_load": out.power_load,
        "power_copper": out.power_copper,
        "power_coil": out.power_coil,
    }


def strut_force_range(model: mujoco.MjModel, actuators) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) [N] of the strut force F = ctrl that MuJoCo applies for the ``actuators``: the
    ctrlrange when ctrl-limited, narrowed by forcerange / gain when force-limited (gain > 0,
    no bias, as the template's strut actuators are). +-inf where unlimited."""
    ids = np.atleast_1d(np.asarray(actuators, dtype=np.int64))
    lo, hi = np.full(ids.shape, -np.inf), np.full(ids.shape, np.inf)
    for k, a in enumerate(ids):
        if model.actuator_ctrllimited[a]:
            lo[k], hi[k] = model.actuator_ctrlrange[a]
        gain = float(model.actuator_gainprm[a, 0])
        if model.actuator_forcelimited[a] and gain > 0:
            lo[k] = max(lo[k], float(model.actuator_forcerange[a, 0]) / gain)
            hi[k] = min(hi[k], float(model.actuator_forcerange[a, 1]) / gain)
    return lo, hi


def _state_text(names: Sequence[str], qpos: np.ndarray, qvel: np.ndarray, peak: np.ndarray) -> str:
    """A simulation's positions and velocities at a block's start, and the block's largest |qvel|."""
    return (describe_values(names, qpos, "m") + "; velocities " + describe_values(names, qvel, "m/s")
            + f"; largest |velocity| in the block {float(np.max(peak)):.3g} m/s")


DIVERGENCE_ADVICE = ("lower dt, check the vehicle's masses and stiffnesses (`regen-mj analytic --modes`), "
                     "or check the controller (NaN or huge commands, too high gains)")


# --------------------------------------------------------------------------------------------
# One loop for every vehicle: N corners (the quarter car is the one-corner case)
# --------------------------------------------------------------------------------------------


class Corners:
    """A vehicle as the engine loop sees it: ``ncorner`` struts, each a suspension slide with its
    ELEMRD (or ideal damper) actuator, a tire actuator reading one road track, and the point of
    the sprung body above it. `QuarterCarCorners` (one corner) and
    `regen_mj.full_car_rollout.FullCarCorners` (four) fill it in; the python loop (`simulate`) and
    the native engine (`regen_mj.native`) read only this.

    Struts are numbered *corner-major*: strut ``c * nsim + s`` is corner c of simulation s, so an
    `Observation` of ``ncorner * nsim`` struts is what a controller sees. Arrays below are (ncorner,)
    unless said; the body point above corner c is ``body_map[c] . q_body`` (column 0 is 1).

    Extension points (docs/simulation.md): a per-corner vehicle constant goes here; a per-step
    signal into `strut_signals`; a vehicle-level metric into ``result``.
    """

    model: mujoco.MjModel
    keyframe: int
    strut_vehicle: VehicleParams  # whose ELEMRD every strut has (StrutDrive, its timestep limit)
    body_names: tuple[str, ...]  # the body joints, e.g. ("heave",) or ("heave", "pitch", "roll")
    body_qpos: np.ndarray  # (nbody,) qpos addresses of the body joints
    body_dof: np.ndarray  # (nbody,)
    body_map: np.ndarray  # (ncorner, nbody)
    suspension_qpos: np.ndarray
    suspension_dof: np.ndarray
    elemrd_actuator: np.ndarray
    tire_actuator: np.ndarray
    tire_stiffness: np.ndarray  # Kt [N/m]
    stroke_limit: np.ndarray  # [m]
    static_tire_load: np.ndarray  # [N]
    road_track: np.ndarray  # which track of a road each corner reads (int)
    road_offset: np.ndarray  # how far ahead of x = u t it reads it [m]
    carrier_mocap: int
    carrier_offset: float  # the carrier's x ahead of x = u t [m]
    state_names: tuple[str, ...]  # body joints then suspensions, for divergence messages

    @property
    def ncorner(self) -> int:
        return len(self.suspension_qpos)

    @property
    def single(self) -> bool:
        """One corner whose body point is the body joint itself: the loop uses live views."""
        return self.ncorner == 1 and self.body_map.shape == (1, 1)

    # -- vehicle specifics (overridden) -----------------------------------------------------------
    def check_timestep(self, dt: float, controller: Controller, elemrd: Elemrd | None) -> None:
        raise NotImplementedError

    def initial_road(self, roads: Sequence[tuple], road_index: np.ndarray) -> np.ndarray:
        """Road height under each patch at t = 0, (ncorner, nsim)."""
        raise NotImplementedError

    def start(self, qpos: np.ndarray, qvel: np.ndarray, zr0: np.ndarray) -> None:
        """Write the start state into (nsim, nq) and (nsim, nv) from `initial_road`."""
        raise NotImplementedError

    def observation(self, nsim: int, qpos: np.ndarray, qvel: np.ndarray) -> Observation:
        """An empty `Observation` of ncorner nsim struts, filled each step by the loop (a subclass
        may add fields, such as live views of the whole state ``qpos``, ``qvel``)."""
        strut = lambda: np.zeros(self.ncorner * nsim)  # noqa: E731
        return Observation(body_position=strut(), suspension_deflection=strut(), suspension_velocity=strut(),
                           body_velocity=strut(), body_acceleration=strut(), road_height=strut())

    def metrics(self, nsim: int, dt: float) -> "VehicleMetrics":
        return VehicleMetrics(self, nsim, dt)

    def named_signals(self, signals: dict[str, np.ndarray], body: dict[str, np.ndarray], nsim: int) -> dict:
        """The signals of a block as logs and sinks name them."""
        return signals

    # -- shared arithmetic ---------------------------------------------------------------------
    def body_point(self, rows: np.ndarray) -> np.ndarray:
        """(n, nsim, nbody) body coordinates -> (n, ncorner nsim) body points above the corners:
        ``q0 + m1 q1 + m2 q2``, left to right (the same bits as the per-step `CornerMap`)."""
        if self.single:
            return rows[:, :, 0]
        out = rows[:, None, :, 0] + self.body_map[:, 1, None] * rows[:, None, :, 1]
        for k in range(2, self.body_map.shape[1]):
            out = out + self.body_map[:, k, None] * rows[:, None, :, k]
        return out.reshape(len(rows), -1)

    def per_strut(self, rows: np.ndarray) -> np.ndarray:
        """(n, nsim, ncorner) per-corner values -> (n, ncorner nsim), corner-major."""
        if self.ncorner == 1:
            return rows[:, :, 0]
        return np.ascontiguousarray(rows.transpose(0, 2, 1)).reshape(len(rows), -1)

    def repeat(self, values: np.ndarray, nsim: int) -> np.ndarray:
        """(ncorner,) -> (ncorner nsim,) corner-major."""
        return np.repeat(np.asarray(values, dtype=float), nsim)


class CornerMap:
    """The body points above the corners into a preallocated (ncorner, nsim) array, every step
    (the operations and order of `Corners.body_point`, so the same bits), without temporaries."""

    def __init__(self, body_map: np.ndarray, nsim: int):
        self.weights = [body_map[:, k, None].copy() for k in range(1, body_map.shape[1])]
        self.tmp = np.empty((body_map.shape[0], nsim))

    def __call__(self, rows: np.ndarray, out: np.ndarray) -> None:
        """``rows`` (nsim, nbody) -> ``out`` (ncorner, nsim)."""
        np.copyto(out, rows[:, 0])
        for k, weight in enumerate(self.weights, start=1):
            np.multiply(weight, rows[:, k], out=self.tmp)
            np.add(out, self.tmp, out=out)


class VehicleMetrics:
    """The metrics of a run, per block: every strut's (`MetricAccumulator`, ISO 2631 Wk at the
    body point above it). A vehicle with more (the full car's body motion) subclasses it."""

    def __init__(self, corners: Corners, nsim: int, dt: float):
        ns = corners.ncorner * nsim
        self.nsim = nsim
        self.struts = MetricAccumulator(ns, stroke_limit=corners.repeat(corners.stroke_limit, nsim),
                                        static_tire_load=corners.repeat(corners.static_tire_load, nsim))
        self.comfort = ComfortAccumulator(ns, dt)  # ISO 2631-1 Wk; the warm-up settles its state

    def add(self, lo: int, signals: dict[str, np.ndarray], body: dict[str, np.ndarray],
            saturated: np.ndarray) -> None:
        """One block; steps before ``lo`` are warm-up (the Wk filter still runs over them)."""
        self.comfort.add(signals["body_acceleration"], skip=lo)
        if lo < len(saturated):
            self.struts.add({**{key: value[lo:] for key, value in signals.items()},
                             "force_saturated": saturated[lo:]})

    def result(self) -> dict[str, np.ndarray]:
        return {**self.struts.result(), **self.comfort.result()}


class QuarterCarCorners(Corners):
    """The quarter car (`regen_mj.model.QuarterCarModel`): one corner, the body's heave."""

    def __init__(self, qcm: QuarterCarModel):
        car = qcm.vehicle.car
        one = lambda value: np.array([value])  # noqa: E731
        self.qcm = qcm
        self.model, self.keyframe, self.strut_vehicle = qcm.model, qcm.keyframe, qcm.vehicle
        self.body_names = ("heave",)
        self.body_qpos, self.body_dof = one(qcm.heave_qpos), one(qcm.heave_dof)
        self.body_map = np.ones((1, 1))
        self.suspension_qpos, self.suspension_dof = one(qcm.suspension_qpos), one(qcm.suspension_dof)
        self.elemrd_actuator, self.tire_actuator = one(qcm.elemrd_actuator), one(qcm.tire_actuator)
        self.tire_stiffness = one(car.tire_stiffness)
        self.stroke_limit, self.static_tire_load = one(car.stroke_limit), one(car.static_tire_load)
        self.road_track, self.road_offset = np.zeros(1, dtype=np.int64), np.zeros(1)
        self.carrier_mocap, self.carrier_offset = qcm.carrier_mocap, 0.0
        self.state_names = ("zs", "zs - zt")

    def check_timestep(self, dt: float, controller: Controller, elemrd: Elemrd | None) -> None:
        # Every mode against dt, with the strut's damping where it is known before the run.
        from .model import check_timestep

        check_timestep(dt, self.strut_vehicle, strut_damping_rate(controller, elemrd))

    def initial_road(self, roads: Sequence[tuple], road_index: np.ndarray) -> np.ndarray:
        return np.array([r[0].height_at(0.0) for r in roads])[road_index][None, :]

    def start(self, qpos: np.ndarray, qvel: np.ndarray, zr0: np.ndarray) -> None:
        qpos[:, self.qcm.heave_qpos] = zr0[0]
        qpos[:, self.qcm.suspension_qpos] = 0.0
        qvel[:, :] = 0.0


def road_heights(corners: Corners, roads: Sequence[tuple], road_index: np.ndarray,
                 position: np.ndarray) -> np.ndarray:
    """Road heights under every patch for the steps at ``position`` = u k dt [m], (n, ncorner nsim)
    corner-major: corner c reads track ``road_track[c]`` at ``position + road_offset[c]``, linear
    between the samples. The samples a block needs are read from each road (roads stream)."""
    origin, spacing, nx = roads[0][0].start, roads[0][0].spacing, roads[0][0].nx
    parts = []
    for track, offset in zip(corners.road_track, corners.road_offset):
        x = position + offset if offset else position
        grid = (x - origin) / spacing
        j = np.minimum(grid.astype(np.int64), nx - 2)
        w = grid - j  # in [0, 1]: the coverage check keeps x inside the road
        j0 = int(j.min())
        samples = np.stack([profile_samples(r[track], j0, int(j.max()) + 2) for r in roads], axis=1)
        j = j - j0
        parts.append((samples[j] * (1.0 - w)[:, None] + samples[j + 1] * w[:, None])[:, road_index])
    return parts[0] if len(parts) == 1 else np.stack(parts, axis=1).reshape(len(position), -1)


def check_roads(corners: Corners, roads: Sequence[tuple], config: RunConfig) -> None:
    """ParameterError unless every road shares one grid that covers the run (and its offsets)."""
    first = roads[0][0]
    spacing, origin, nx = first.spacing, first.start, first.nx
    if any(t.spacing != spacing or t.start != origin or t.nx != nx for r in roads for t in r):
        raise ParameterError("batched roads must share spacing, start and length")
    end = config.speed * (config.nsteps - 1) * config.dt
    lead = float(np.max(corners.road_offset))
    if lead:
        end = end + lead
    if origin > 0 or first.end < end:
        raise ParameterError(f"road covers x = {origin:g} to {first.end:g} m; the run needs 0 to {end:g} m")


def strut_signals(corners: Corners, elemrd: Elemrd | None, *, zs, x, v, acceleration, road, force,
                  coil_current, yield_force, generator_current, full: bool, nsim: int,
                  mr_shape=None) -> dict[str, np.ndarray]:
    """The per-strut signals of a block, each (n, ncorner nsim): what the metrics read (``full``:
    every `LOG_SIGNALS` entry). Both engines compute them here from their recorded states.

    ``force`` is the force MuJoCo applied; ``generator_current`` None unless it is a state;
    ``mr_shape`` the Bouc-Wen state w (None: the Bingham law)."""
    kt = corners.tire_stiffness[0] if corners.ncorner == 1 else corners.repeat(corners.tire_stiffness, nsim)
    signals = {
        "road_height": road,
        "body_position": zs,
        "wheel_position": zs - x,
        "suspension_deflection": x,
        "suspension_velocity": v,
        "body_acceleration": acceleration,
        "dynamic_tire_load": kt * (zs - x - road),
        "coil_current": coil_current,
        "yield_force": yield_force,
        "force": force,
        "power_dissipated": force * v,
    }
    signals.update(_electrical(elemrd, x, v, yield_force, coil_current, full=full,
                               generator_current=generator_current, mr_shape=mr_shape))
    return signals


def body_signals(corners: Corners, qpos: np.ndarray, qacc: np.ndarray) -> dict[str, np.ndarray]:
    """Each body joint's position and acceleration over a block, (n, nsim): ``<name>`` and ``<name>_acc``."""
    out = {}
    for name, q, d in zip(corners.body_names, corners.body_qpos, corners.body_dof):
        out[name] = qpos[:, :, q]
        out[name + "_acc"] = qacc[:, :, d]
    return out


def progress_bar(progress: bool | None, nsteps: int):
    """A `regen_mj.progress.Progress` for the run, or None (short runs, unless asked)."""
    if progress or (progress is None and nsteps >= PROGRESS_MIN_STEPS):
        from .progress import Progress  # a bar on a terminal, plain lines elsewhere; --quiet: none

        return Progress("run", nsteps, unit="steps", enabled=progress)
    return None


@quiet_mujoco_log()
def simulate(
    corners: Corners,
    stepper: Stepper,
    controller: Controller,
    config: RunConfig,
    roads: Sequence[tuple],
    road_index: np.ndarray,
    seeds: list[int],
    record: bool,
    progress: bool | None,
    sink: Callable[[Block], None] | None = None,
    *,
    plant: Any = None,
) -> Rollout:
    """The Python closed loop: ``nsim`` simulations (``stepper``) of the vehicle ``corners``, the
    controller called in Python before every physics step.

    ``roads[r]`` is a tuple of tracks (one for the quarter car, left and right for the full car);
    simulation s drives on ``roads[road_index[s]]``.

    ``plant``: where the ELEMRD's physics runs. None: the numpy reference (`StrutDrive` turns the
    command into the strut force written into ctrl; ``engine="python"``, the oracle the plugin is
    tested against). A `regen_mj.native.PluginPlant` (the default for a Python controller of the
    coil current, `regen_mj.engine`): ``stepper`` steps the native model, the command goes into
    ctrl as the plugin's ``current`` law reads it, and the strut's states and force are read back
    from the plugin after each step (one implementation of the damper on the stepping path)."""
    nsim, dt, u = stepper.nsim, config.dt, config.speed
    nc = corners.ncorner
    ns = nc * nsim
    full_signals = record or sink is not None
    if plant is not None and controller.output != "current":
        raise ParameterError(f"the plugin plant takes a coil current; controller output is {controller.output!r}")
    drive = StrutDrive(corners.strut_vehicle, controller.output, ns, dt)
    elemrd = drive.elemrd
    controller.reset(ns, dt)
    corners.check_timestep(dt, controller, elemrd)
    check_roads(corners, roads, config)

    qpos, qvel, qacc, ctrl = stepper.qpos, stepper.qvel, stepper.qacc, stepper.ctrl
    zr0 = corners.initial_road(roads, road_index)
    corners.start(qpos, qvel, zr0)
    if plant is not None:
        plant.start(stepper, road_index, len(roads[0]))

    iq, isq = corners.body_qpos, corners.suspension_qpos
    idof, dsq = corners.body_dof, corners.suspension_dof
    ie: Any = corners.elemrd_actuator  # an int index for one corner (scalar writes), else (N,)
    it: Any = corners.tire_actuator
    if corners.single:
        # One corner: the observation's fields are live views of the state (no copy a step).
        ie, it = int(ie[0]), int(it[0])
        acceleration = np.zeros(nsim)
        wheel_acceleration = np.zeros(nsim)
        track = int(corners.road_track[0])
        observation = Observation(
            body_position=qpos[:, int(iq[0])], suspension_deflection=qpos[:, int(isq[0])],
            suspension_velocity=qvel[:, int(dsq[0])], body_velocity=qvel[:, int(idof[0])],
            body_acceleration=acceleration, road_height=np.array(zr0[0]),
            wheel_acceleration=wheel_acceleration,
            road_ahead=RoadAhead([r[track] for r in roads], road_index, u))
    else:
        observation = corners.observation(nsim, qpos, qvel)
        corner_map = CornerMap(corners.body_map, nsim)
        o_zs, o_x, o_v, o_vs, o_as, o_zr = (getattr(observation, name).reshape(nc, nsim) for name in (
            "body_position", "suspension_deflection", "suspension_velocity", "body_velocity",
            "body_acceleration", "road_height"))
        # Slices (views, no copy) where the body joints are consecutive, as the templates have them.
        consecutive = lambda idx: slice(int(idx[0]), int(idx[0]) + len(idx)) if list(idx) == list(range(idx[0], idx[0] + len(idx))) else idx  # noqa: E731
        body_q, body_d = consecutive(iq), consecutive(idof)
    deflection, velocity = observation.suspension_deflection, observation.suspension_velocity

    nsteps = config.nsteps
    time = np.arange(nsteps) * dt if record else TimeGrid(nsteps, dt)
    first_metric_step = config.first_metric_step
    metrics = corners.metrics(nsim, dt)
    logs: dict[str, list[np.ndarray]] = {}
    mocap_x = stepper.mocap_pos[:, corners.carrier_mocap, :1]
    x_carrier = corners.carrier_offset
    force_low: Any
    force_high: Any
    force_low, force_high = strut_force_range(corners.model, corners.elemrd_actuator)
    if plant is not None:  # ctrl is the current there: the force is limited by forcerange (MuJoCo clamps)
        force_high = corners.model.actuator_forcerange[corners.elemrd_actuator, 1].astype(float)
        force_low = -force_high
    if nc == 1:
        force_low, force_high = float(force_low[0]), float(force_high[0])
    else:
        force_low, force_high = np.repeat(force_low, nsim), np.repeat(force_high, nsim)  # corner-major
    watch = WarningWatch(stepper.warning_counts)
    state_q, state_d = [*iq, *isq], [*idof, *dsq]
    bar = progress_bar(progress, nsteps)

    # Per-step buffers: whole state rows are copied (one contiguous copy each), the rest derived
    # per block, vectorised, after the block.
    b_qpos = np.empty((BLOCK_STEPS,) + qpos.shape)
    b_qvel = np.empty((BLOCK_STEPS,) + qvel.shape)
    b_qacc = np.empty((BLOCK_STEPS,) + qacc.shape)
    b_f = np.empty((BLOCK_STEPS, ns))
    b_sat = np.zeros((BLOCK_STEPS, ns), dtype=bool)
    b_i = np.zeros((BLOCK_STEPS, ns))
    b_y = np.zeros((BLOCK_STEPS, ns))
    inductive = drive.inductive
    b_g = np.zeros((BLOCK_STEPS if inductive else 0, ns))  # generator current, a state (empty: not one)
    hysteretic = elemrd is not None and elemrd.hysteretic
    b_w = np.zeros((BLOCK_STEPS if hysteretic else 0, ns))  # Bouc-Wen w, a state (Fa = y w)
    # A new per-strut state of the drive: a buffer here, filled beside b_i, passed to strut_signals.
    chain = drive.chain  # the self-powered loop, one per strut (regen_mj.energy), or None
    if chain is not None:
        from . import energy

        chain.account_start = first_metric_step
        b_e = np.zeros((BLOCK_STEPS, len(energy.SIGNALS), ns))
    log_names = LOG_SIGNALS + (energy.extra_signals(LOG_SIGNALS) if chain is not None else ())
    for start in range(0, nsteps, BLOCK_STEPS):
        n = min(BLOCK_STEPS, nsteps - start)
        k = np.arange(start, start + n)
        position = u * k * dt  # x = u t of the rear (quarter car: the only) patch [m]
        block_road = road_heights(corners, roads, road_index, position)  # (n, ns)
        carrier = position + x_carrier if x_carrier else position
        for j_step in range(n):
            zr = block_road[j_step]
            if corners.single:
                observation.road_height = zr
            else:
                o_zr[:] = zr.reshape(nc, nsim)
                o_x[:] = qpos[:, isq].T
                o_v[:] = qvel[:, dsq].T
                corner_map(qpos[:, body_q], o_zs)
                corner_map(qvel[:, body_d], o_vs)
            observation.time = (start + j_step) * dt
            # The demand goes to ctrl as it is: MuJoCo clamps it to the actuator's range (and
            # warns on NaN or > 1e10, which WarningWatch turns into an error); the block below
            # clamps the same way for the signals and metrics.
            command = controller(observation)
            if start == 0 and j_step == 0:  # once: a user controller's output shape and type
                _check_command(controller, command, ns)
            if plant is not None:  # the plugin's current law reads the command; the tire, the road
                if corners.single:
                    ctrl[:, ie] = command
                else:
                    ctrl[:, ie] = command.reshape(nc, nsim).T
            else:
                force = drive.step(command, deflection, velocity)
                if elemrd is not None:
                    b_i[j_step] = drive.current
                    b_y[j_step] = drive.yield_force
                    if inductive:
                        b_g[j_step] = drive.generator_current
                    if hysteretic:
                        b_w[j_step] = drive.hysteresis
                    if chain is not None:
                        b_e[j_step] = chain.signals
                if corners.single:
                    ctrl[:, ie] = force
                    ctrl[:, it] = zr
                else:
                    ctrl[:, ie] = force.reshape(nc, nsim).T
                    ctrl[:, it] = o_zr.T
                b_f[j_step] = force
            mocap_x[:, 0] = carrier[j_step]
            b_qpos[j_step] = qpos
            b_qvel[j_step] = qvel
            stepper.step()
            b_qacc[j_step] = qacc
            if plant is not None:  # step n's strut states and applied force, from the plugin
                plant.read(stepper, j_step, force=b_f, current=b_i, yield_force=b_y,
                           generator=b_g if inductive else None, hysteresis=b_w if hysteretic else None,
                           energy=b_e if chain is not None else None)
            if corners.single:
                acceleration[:] = qacc[:, int(idof[0])]
                np.subtract(acceleration, qacc[:, int(dsq[0])], out=wheel_acceleration)  # zt'' = zs'' - x''
            else:
                corner_map(qacc[:, body_d], o_as)
        bq, bv, ba = b_qpos[:n], b_qvel[:n], b_qacc[:n]
        t_start, t_end = start * dt, (start + n) * dt
        watch.check(t_start, t_end, lambda sim, bq=bq, bv=bv: _state_text(
            corners.state_names, bq[0, sim, state_q], bv[0, sim, state_d], np.abs(bv[:, sim])),
            DIVERGENCE_ADVICE)
        if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(bq))):
            raise SimulationError(
                f"simulation diverged between t = {t_start:.6g} and {t_end:.6g} s (non-finite state): "
                f"{DIVERGENCE_ADVICE} (dt now {dt} s)")
        if plant is None:
            # The force MuJoCo applied: the demand clamped to the actuator's range, as MuJoCo does.
            applied = np.minimum(np.maximum(b_f[:n], force_low), force_high)
            np.not_equal(applied, b_f[:n], out=b_sat[:n])
        else:  # the plugin's force as MuJoCo applied it; saturated where it sits at the limit
            applied = b_f[:n]
            np.greater_equal(np.abs(applied), force_high, out=b_sat[:n])
        signals = strut_signals(
            corners, elemrd, zs=corners.body_point(bq[:, :, iq]), x=corners.per_strut(bq[:, :, isq]),
            v=corners.per_strut(bv[:, :, dsq]), acceleration=corners.body_point(ba[:, :, idof]),
            road=block_road, force=applied, coil_current=b_i[:n], yield_force=b_y[:n],
            generator_current=b_g[:n] if inductive else None, full=full_signals, nsim=nsim,
            mr_shape=b_w[:n] if hysteretic else None)
        if chain is not None:
            signals.update(energy.block_signals(b_e[:n]))
        body = body_signals(corners, bq, ba)
        metrics.add(max(first_metric_step - start, 0), signals, body, b_sat[:n])
        if full_signals:
            named = corners.named_signals(signals, body, nsim)
            if record:
                for name in (log_names if corners.single else named):
                    logs.setdefault(name, []).append(np.array(named[name]))
            if sink is not None:
                # Only the carrier's x moves (set above each step); the rest of mocap_pos is fixed.
                b_mocap = np.repeat(stepper.mocap_pos[None], n, axis=0)
                b_mocap[:, :, corners.carrier_mocap, 0] = carrier[:, None]
                sink(Block(start=start, time=time[start:start + n], travel=carrier, qpos=bq,
                           qvel=bv, signals=named, model=corners.model, mocap_pos=b_mocap))
        if bar is not None:
            bar.update(n)
    if bar is not None:
        bar.close()

    log = {name: np.concatenate(parts, axis=0) for name, parts in logs.items()} if record else None
    results = metrics.result()
    if plant is not None and chain is not None:  # the plugin loop's accounts, from its states
        results.update(plant.accounts(stepper, config, nsim))
    elif chain is not None:  # the loop's accounts over the metric window (per corner on the full car)
        results.update(energy.vehicle_accounts(chain, nc, nsim, u * (nsteps - first_metric_step) * dt))
    return Rollout(metrics=results, time=time, log=log, config=config,
                   controller=controller.describe(), seeds=seeds)


def _check_command(controller: Controller, command: Any, ns: int) -> None:
    """ParameterError unless ``command`` (a controller's first output) is ``ns`` real numbers: a
    wrong shape, a string or None otherwise failed inside numpy (ValueError, UFuncTypeError)."""
    array = np.asarray(command) if command is not None else None
    if array is None or array.shape != (ns,) or not (np.issubdtype(array.dtype, np.number)
                                                     and not np.issubdtype(array.dtype, np.complexfloating)):
        what = getattr(controller, "name", type(controller).__name__)
        got = "None" if array is None else f"shape {array.shape}, dtype {array.dtype}"
        raise ParameterError(f"controller {what!r} returned {got}: accepted is one real number per strut, "
                             f"shape ({ns},) (its output {controller.output!r})")


def _simulate(
    qcm: QuarterCarModel,
    stepper: Stepper,
    controller: Controller,
    config: RunConfig,
    roads: Sequence[RoadProfile | RoadStream],
    road_index: np.ndarray,
    seeds: list[int],
    record: bool,
    progress: bool | None,
    sink: Callable[[Block], None] | None = None,
) -> Rollout:
    """`simulate` for the quarter car ``qcm`` on the profiles ``roads`` (kept for callers that
    compile the model once, as the benchmark does)."""
    return simulate(QuarterCarCorners(qcm), stepper, controller, config, [(r,) for r in roads], road_index,
                    seeds, record, progress, sink)


def _shown_road(road, sink) -> RoadProfile | None:
    """The road the model's heightfield shows: the whole profile when a sink (viewer, MCAP log)
    draws the scene, else none (a flat stand-in: physics never reads the heightfield, and a whole
    road would make memory grow with the duration)."""
    if sink is None:
        return None
    return road.profile() if isinstance(road, RoadStream) else road


def run(
    controller: Controller,
    config: RunConfig | None = None,
    vehicle: VehicleParams | None = None,
    *,
    record: bool = True,
    progress: bool | None = None,
    road: RoadProfile | None = None,
    sink: Callable[[Block], None] | None = None,
) -> Rollout:
    """One rollout on an `MjData`. ``road`` overrides the profile drawn from ``config.seed``.

    ``vehicle`` None: the default vehicle (`regen_mj.params.default_vehicle`: damper dynamics,
    bump stops, FEM generator tables); ``VehicleParams()`` is the paper's model as printed.

    ``sink`` (optional) is called with every `Block` of steps as the run goes (streaming logs).
    ``progress``: True/False forces progress on stderr on/off (`regen_mj.progress`); None shows
    it for runs of `PROGRESS_MIN_STEPS` or more, unless ``--quiet``.
    """
    config = config or RunConfig()
    vehicle = vehicle or default_vehicle()
    check_run_arguments(controller, config, vehicle)
    profile = road if road is not None else make_road_stream(config)
    qcm = build_quarter_car(vehicle, road=_shown_road(profile, sink), timestep=config.dt)
    stepper = SingleStepper(qcm)
    return _simulate(
        qcm, stepper, controller, config, [profile], np.zeros(1, dtype=np.int64), [config.seed],
        record, progress, sink,
    )


def run_batch(
    controller: Controller,
    config: RunConfig | None = None,
    vehicle: VehicleParams | None = None,
    *,
    seeds: Sequence[int] | None = None,
    nsim: int | None = None,
    nthread: int = 0,
    record: bool = False,
    progress: bool | None = None,
    sink: Callable[[Block], None] | None = None,
) -> Rollout:
    """Many rollouts at once on `mujoco.batch.Batch` (``vehicle`` None: the default vehicle, as `run`).

    Simulation i drives on the road of ``seeds[i]`` (equal seeds share one profile: common random
    roads); with ``seeds`` None, all ``nsim`` simulations use ``config.seed``. Controller options
    may be arrays of length nsim (parameter sets). Simulation i equals ``run`` with that seed.
    """
    config = config or RunConfig()
    vehicle = vehicle or default_vehicle()
    check_run_arguments(controller, config, vehicle)
    validate.integer_at_least(nthread, 0, "nthread")
    seeds, unique, road_index = validate.batch_seeds(seeds, nsim, config.seed)  # [1.7] is no seed
    roads = [make_road_stream(config, seed) for seed in unique]
    qcm = build_quarter_car(vehicle, road=_shown_road(roads[0], sink), timestep=config.dt)
    stepper = BatchStepper(qcm, len(seeds), nthread)
    return _simulate(qcm, stepper, controller, config, roads, road_index, seeds, record, progress, sink)
