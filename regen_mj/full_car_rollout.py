"""Full-car rollouts: one `MjData` or a `mujoco.batch.Batch`, same code, bit-identical.

The full car is `FullCarCorners` to the one engine loop of `regen_mj.rollout` (`simulate`; the
native engine: `regen_mj.native.run_full_car`), with `FullCarMetrics` for its body and
per-corner metrics. The per-step protocol is the quarter car's: read the state, ask the
controller for a command, turn it into strut forces with `StrutDrive`, write them and the road
heights under the four patches to ``ctrl``, step. The four struts of nsim cars are driven as one
vector of ``4 nsim`` struts in *corner-major* order (strut ``c * nsim + s`` is corner
``CORNERS[c]`` of simulation s), so the front struts are the first half and the rear struts the
second: a controller sees an `Observation` of 4 nsim struts, and `AxleControllers` hands each
axle's contiguous half to its own quarter-car controller without copying.

Roads: two tracks (`regen_mj.road_tracks`); the rear wheels run at x = u t, the fronts one
wheelbase ahead (``rear_lag``), so the rears meet the fronts' profile L / u later. Scenarios:
"iso" (random two-track road), "roll-bump" (a bump under the left track only), "pitch-step"
(a step under both tracks, met by the fronts first).
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import numpy as np

from .comfort import COMFORT_KEYS, ComfortAccumulator
from .control import Controller, Observation
from .full_car import CORNERS, FullCarModel, FullCarParams, build_full_car, check_timestep, default_full_car
from .errors import NotFoundError
from .metrics import REGIME_KEYS, _per_sim_sum
from .params import ParameterError, VehicleParams
from .plugin.laws import native_name
from .road import ROAD_MARGIN, FunctionStream, RoadProfile, _sample_count
from .road_tracks import TwoTrackRoad, generate_track_streams
from .rollout import (BatchStepper, Block, Corners, Rollout, RunConfig, SingleStepper, Stepper,
                      VehicleMetrics, road_heights, simulate)
from .stability import strut_damping_rate

SCENARIOS = ("iso", "roll-bump", "pitch-step")
BUMP_HEIGHT = 0.05  # roll-bump: raised-cosine bump under the left track [m]
BUMP_LENGTH = 1.0  # its length along the road [m]
STEP_HEIGHT = 0.02  # pitch-step: step up under both tracks [m]
STEP_RAMP = 0.05  # ramped over this length [m] (a sharper step only excites the wheel hop harder)
EVENT_DELAY = 0.5  # the fronts meet the bump or step this long after the warm-up [s]

BODY_SIGNALS = ("heave", "pitch", "roll", "heave_acc", "pitch_acc", "roll_acc")
CORNER_SIGNALS = ("road_height", "suspension_deflection", "suspension_velocity", "body_acceleration",
                  "dynamic_tire_load", "coil_current", "yield_force", "generator_current", "force",
                  "power_dissipated", "power_generated", "power_load")


class FullCarObservation(Observation):
    """An `Observation` of 4 nsim struts (corner-major) plus the whole state, for full-car laws.

    Strut fields: ``body_position``/``body_velocity``/``body_acceleration`` are the body point
    above each corner (small-angle map ``z - x_c theta + y_c phi``), the suspension fields that
    corner's slide, ``road_height`` the road under its patch. ``qpos`` (nsim, nq) and ``qvel``
    (nsim, nv) are live views of the MuJoCo state (privileged, like the road)."""

    __slots__ = ("qpos", "qvel", "nsim")


class AxleControllers:
    """One quarter-car controller per axle: ``front`` drives the fl and fr struts, ``rear`` rl, rr.

    Each gets an `Observation` of its own 2 nsim struts (views into the full observation), so a
    controller designed with its axle's quarter car (`FullCarParams.quarter_car`) runs as is."""

    def __init__(self, front: Controller, rear: Controller):
        if front.output != rear.output:
            raise ParameterError(f"front and rear controllers must share an output, got "
                                 f"{front.output!r} and {rear.output!r}")
        self.front, self.rear = front, rear
        self.output = front.output
        self._parent: Observation | None = None
        self._subs: tuple[Observation, Observation] | None = None
        self._out = np.zeros(0)

    def reset(self, nsim: int, dt: float) -> None:
        if nsim % 2:
            raise ParameterError(f"AxleControllers: {nsim} struts is not two axles' worth")
        self.front.reset(nsim // 2, dt)
        self.rear.reset(nsim // 2, dt)
        self._parent, self._subs = None, None
        self._out = np.zeros(nsim)

    def _split(self, observation: Observation) -> tuple[Observation, Observation]:
        half = len(observation.suspension_deflection) // 2
        subs = []
        for part in (slice(0, half), slice(half, 2 * half)):
            subs.append(Observation(
                body_position=observation.body_position[part],
                suspension_deflection=observation.suspension_deflection[part],
                suspension_velocity=observation.suspension_velocity[part],
                body_velocity=observation.body_velocity[part],
                body_acceleration=observation.body_acceleration[part],
                road_height=observation.road_height[part]))
        return subs[0], subs[1]

    def __call__(self, observation: Observation) -> np.ndarray:
        if observation is not self._parent:
            self._parent, self._subs = observation, self._split(observation)
        front, rear = self._subs
        front.time = rear.time = observation.time
        half = len(self._out) // 2
        self._out[:half] = self.front(front)
        self._out[half:] = self.rear(rear)
        return self._out

    def describe(self) -> dict[str, Any]:
        return {"controller": "per-axle", "front": self.front.describe(), "rear": self.rear.describe()}

    @property
    def native_name(self) -> str | None:
        """"per-axle" where both axles' laws run in the plugin (`regen_mj.native.corner_laws` gives
        each corner its axle's law), else None."""
        both = native_name(self.front) is not None and native_name(self.rear) is not None
        return "per-axle" if both else None


def per_axle(params: FullCarParams, factory: Callable[[str, VehicleParams], Controller]) -> AxleControllers:
    """`AxleControllers` from ``factory(axle, quarter_car_vehicle)`` for "front" and "rear"."""
    return AxleControllers(factory("front", params.quarter_car("front")),
                           factory("rear", params.quarter_car("rear")))


def passive_controller(params: FullCarParams) -> AxleControllers:
    """The reference passive dampers, each axle at its own ``passive_damping`` [N s/m]."""
    from regen_mj.controllers.passive import PassiveDamper

    return per_axle(params, lambda axle, v: PassiveDamper(getattr(params, axle).passive_damping))


# --------------------------------------------------------------------------------------------
# Roads
# --------------------------------------------------------------------------------------------


def road_length(config: RunConfig, params: FullCarParams) -> float:
    """Profile length a run needs [m]: the rears cover [0, u T], the fronts one wheelbase more."""
    return config.speed * config.duration + params.body.wheelbase + ROAD_MARGIN


def _scenario_tracks(scenario: str, config: RunConfig, params: FullCarParams) -> TwoTrackRoad:
    """A ``scenario`` road's tracks as `RoadProfile`s (the dm-control tasks)."""
    return _scenario_streams(scenario, config, params).profiles()


def _scenario_streams(scenario: str, config: RunConfig, params: FullCarParams) -> TwoTrackRoad:
    dx = config.profile_spacing
    nx = _sample_count(road_length(config, params), dx)
    x0 = params.body.wheelbase + config.speed * (config.warmup + EVENT_DELAY)  # the fronts arrive
    if scenario == "roll-bump":
        def bump(x: np.ndarray) -> np.ndarray:
            inside = (x >= x0) & (x <= x0 + BUMP_LENGTH)
            return np.where(inside, 0.5 * BUMP_HEIGHT * (1.0 - np.cos(2.0 * math.pi * (x - x0) / BUMP_LENGTH)), 0.0)
        left, right = FunctionStream(bump, nx, dx), FunctionStream(np.zeros_like, nx, dx)
    else:
        step = FunctionStream(lambda x: STEP_HEIGHT * np.clip((x - x0) / STEP_RAMP, 0.0, 1.0), nx, dx)
        left = right = step
    return TwoTrackRoad(left=left, right=right, coherence="custom", track=params.body.track_front)


def make_track_streams(config: RunConfig, params: FullCarParams, *, coherence: str = "iso",
                       scenario: str = "iso", seed: int | None = None) -> TwoTrackRoad:
    """The two tracks of a run as streams (memory independent of the duration): ``config.road``
    drawn from ``seed`` (default ``config.seed``) with the left/right ``coherence``
    (`regen_mj.road_tracks.generate_track_streams`), or a deterministic ``scenario`` road."""
    if scenario not in SCENARIOS:
        raise NotFoundError("scenario", scenario, SCENARIOS)
    if scenario != "iso":
        # The event must be inside the run, every wheel past it: a run that ended before it measured
        # a car at rest and reported it with exit 0 (adversarial round, issue 22).
        extent = BUMP_LENGTH if scenario == "roll-bump" else STEP_RAMP
        passed = config.warmup + EVENT_DELAY + (extent + params.body.wheelbase) / config.speed
        if config.duration <= passed:
            raise ParameterError(
                f"duration = {config.duration!r} s: the {scenario} scenario's rear wheels are past its event at "
                f"t = {passed:.4g} s (warm-up {config.warmup:g} s + {EVENT_DELAY:g} s, then {extent:g} m and the "
                f"{params.body.wheelbase:g} m wheelbase at {config.speed:g} m/s); accepted is a longer run")
        return _scenario_streams(scenario, config, params)
    rng = np.random.default_rng(config.seed if seed is None else seed)
    return generate_track_streams(config.road, road_length(config, params), config.profile_spacing, rng,
                                  coherence=coherence, track=params.body.track_front, speed=config.speed)


def make_tracks(config: RunConfig, params: FullCarParams, *, coherence: str = "iso",
                scenario: str = "iso", seed: int | None = None) -> TwoTrackRoad:
    """The two tracks a run drives on (`make_track_streams`), whole, as `RoadProfile`s."""
    return make_track_streams(config, params, coherence=coherence, scenario=scenario, seed=seed).profiles()


def _shown_tracks(tracks: TwoTrackRoad, sink) -> tuple[RoadProfile | None, RoadProfile | None]:
    """The tracks the heightfield shows: whole when a sink draws the scene, else none (flat)."""
    if sink is None:
        return None, None
    whole = tracks.profiles()
    return whole.left, whole.right


# --------------------------------------------------------------------------------------------
# Engine
# --------------------------------------------------------------------------------------------


def _strut_vehicle(params: FullCarParams) -> VehicleParams:
    """The axle quarter car whose ELEMRD timestep limit is the tighter (smaller relative mass)."""
    front, rear = params.quarter_car("front"), params.quarter_car("rear")
    rel = lambda v: v.car.sprung_mass * v.car.unsprung_mass / (v.car.sprung_mass + v.car.unsprung_mass)  # noqa: E731
    return front if rel(front) <= rel(rear) else rear


def _strut_damping(controller: Controller, elemrd) -> float | None:
    """The struts' largest linearised damping [N s/m] (`regen_mj.stability.strut_damping_rate`);
    per-axle controllers give the larger of their two."""
    if isinstance(controller, AxleControllers) and elemrd is None:
        rates = [strut_damping_rate(c, None) for c in (controller.front, controller.rear)]
        return None if None in rates else max(rates)
    return strut_damping_rate(controller, elemrd)


def _corner_values(body: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
    """Body point above each corner from (..., nsim, 3) [z, theta, phi] -> (..., 4, nsim)."""
    z, th, ph = body[..., None, :, 0], body[..., None, :, 1], body[..., None, :, 2]
    return z + cx[:, None] * th + cy[:, None] * ph


class _CornerMap:
    """`_corner_values` into a preallocated (4, nsim) array, the same operations in the same order
    (so the same bits), without temporaries: it runs three times every physics step."""

    def __init__(self, cx: np.ndarray, cy: np.ndarray, nsim: int):
        self.cx, self.cy = cx[:, None].copy(), cy[:, None].copy()
        self.t1, self.t2 = np.empty((4, nsim)), np.empty((4, nsim))

    def __call__(self, rows: np.ndarray, out: np.ndarray) -> None:
        np.multiply(self.cx, rows[:, 1], out=self.t1)
        np.multiply(self.cy, rows[:, 2], out=self.t2)
        np.add(rows[:, 0], self.t1, out=out)
        np.add(out, self.t2, out=out)


def start_pose(params: FullCarParams, zr0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Heave [m], pitch and roll [rad] a run starts from, each (nsim,), given the road heights
    under the four patches at t = 0, ``zr0`` (4, nsim) corner-major; suspensions at static deflection.

    The body plane fitted (least squares) through the four road heights: the static equilibrium
    over that road when it has no warp (any two-track road with rear_lag = 0, identical tracks),
    else a transient in the warm-up. The roll column of the fit is orthogonal to heave and pitch,
    so the fit is the plane through the axle means plus the roll of the left-right differences
    (exactly 0 for identical tracks). The engine and the full-car tasks both start here."""
    a, b = params.body.cg_to_front_axle, params.body.cg_to_rear_axle
    tf, tr = params.body.track_front, params.body.track_rear
    front_mean, rear_mean = 0.5 * (zr0[0] + zr0[1]), 0.5 * (zr0[2] + zr0[3])
    heave = (b * front_mean + a * rear_mean) / (a + b)
    pitch = (rear_mean - front_mean) / (a + b)
    roll = (tf * (zr0[0] - zr0[1]) + tr * (zr0[2] - zr0[3])) / (tf * tf + tr * tr)
    return heave, pitch, roll


class FullCarCorners(Corners):
    """The full car (`regen_mj.full_car.FullCarModel`) as the engine loop sees it: four corners in
    `CORNERS` order, the body's heave, pitch and roll, corner c above ``z - x_c theta + y_c phi``.
    The fronts read their track ``rear_lag`` [m] ahead of the rears."""

    def __init__(self, fcm: FullCarModel, rear_lag: float | None = None):
        params = fcm.params
        lag = params.body.wheelbase if rear_lag is None else float(rear_lag)
        if not (math.isfinite(lag) and lag >= 0):
            raise ParameterError(f"rear_lag = {rear_lag!r} m: accepted range is a finite number >= 0")
        self.fcm, self.params = fcm, params
        self.model, self.keyframe = fcm.model, fcm.keyframe
        self.strut_vehicle = _strut_vehicle(params)
        self.body_names = ("heave", "pitch", "roll")
        self.body_qpos, self.body_dof = fcm.body_qpos, fcm.body_dof
        self.body_map = np.column_stack([np.ones(4), -params.corner_x, params.corner_y])
        self.suspension_qpos, self.suspension_dof = fcm.suspension_qpos, fcm.suspension_dof
        self.elemrd_actuator, self.tire_actuator = fcm.elemrd_actuator, fcm.tire_actuator
        self.tire_stiffness = params.per_corner("tire_stiffness")
        self.stroke_limit = params.per_corner("stroke_limit")  # where each bump stop, if fitted, engages
        self.static_tire_load = params.static_tire_load
        # Corner c reads track (left, right, left, right) at (front, front, rear, rear).
        self.road_track = np.array([0, 1, 0, 1])
        self.road_offset = np.array([lag, lag, 0.0, 0.0])
        self.carrier_mocap = fcm.carrier_mocap
        self.carrier_offset = params.body.cg_to_rear_axle  # the carrier (CoM) is b ahead of the rear patches
        self.state_names = ("heave", "pitch", "roll", *(f"suspension_{c}" for c in CORNERS))

    def check_timestep(self, dt: float, controller: Controller, elemrd) -> None:
        check_timestep(dt, self.params, _strut_damping(controller, elemrd))

    def initial_road(self, roads: Sequence[tuple], road_index: np.ndarray) -> np.ndarray:
        return road_heights(self, roads, road_index, np.zeros(1))[0].reshape(4, -1)

    def start(self, qpos: np.ndarray, qvel: np.ndarray, zr0: np.ndarray) -> None:
        ib = self.body_qpos
        qpos[:, :] = 0.0
        qvel[:, :] = 0.0
        qpos[:, ib[0]], qpos[:, ib[1]], qpos[:, ib[2]] = start_pose(self.params, zr0)

    def observation(self, nsim: int, qpos: np.ndarray, qvel: np.ndarray) -> Observation:
        strut = super().observation(nsim, qpos, qvel)
        observation = FullCarObservation(**{name: getattr(strut, name) for name in (
            "body_position", "suspension_deflection", "suspension_velocity", "body_velocity",
            "body_acceleration", "road_height")})
        observation.qpos, observation.qvel, observation.nsim = qpos, qvel, nsim
        return observation

    def metrics(self, nsim: int, dt: float) -> VehicleMetrics:
        return FullCarMetrics(self, nsim, dt)

    def named_signals(self, signals: dict[str, np.ndarray], body: dict[str, np.ndarray], nsim: int) -> dict:
        """``<signal>_<corner>`` for `CORNER_SIGNALS`, after the body's `BODY_SIGNALS`."""
        named = {name: body[name] for name in BODY_SIGNALS}
        n = len(signals["force"])
        from .energy import extra_signals  # the self-powered loop's, when it runs

        for name in CORNER_SIGNALS + extra_signals(CORNER_SIGNALS, signals):
            per = signals[name].reshape(n, 4, nsim)
            for c, corner in enumerate(CORNERS):
                named[f"{name}_{corner}"] = per[:, c]
        return named


class FullCarMetrics(VehicleMetrics):
    """Per-corner metrics (suffix ``_<corner>``), the four powers summed, the body's heave, pitch
    and roll (RMS accelerations, peaks, heave Wk at the CoM), and regime fractions counted when any
    corner is outside."""

    def __init__(self, corners: FullCarCorners, nsim: int, dt: float):
        super().__init__(corners, nsim, dt)
        # Overall regime fractions: the time any corner is outside (counted per simulation).
        self.any_outside = {key: np.zeros(nsim, dtype=np.int64) for key in REGIME_KEYS}
        self.stroke_limit = self.struts.stroke_limit.reshape(4, nsim)
        self.tire_load = self.struts.static_tire_load.reshape(4, nsim)
        # ISO 2631-1 Wk at the seat-free body points (the struts'), and the heave at the CoM.
        self.heave_comfort = ComfortAccumulator(nsim, dt)
        self.body_sums = {k: np.zeros(nsim) for k in ("heave_acc2", "pitch_acc2", "roll_acc2")}
        self.body_peaks = {k: np.zeros(nsim) for k in ("heave", "pitch", "roll")}
        self.nmetric = 0

    def add(self, lo: int, signals: dict[str, np.ndarray], body: dict[str, np.ndarray],
            saturated: np.ndarray) -> None:
        super().add(lo, signals, body, saturated)
        nsim, n = self.nsim, len(saturated)
        self.heave_comfort.add(body["heave_acc"], skip=lo)
        if lo >= n:
            return
        self.nmetric += n - lo
        outside = {
            "sws_over_limit_fraction": np.abs(signals["suspension_deflection"][lo:].reshape(-1, 4, nsim)) > self.stroke_limit,
            "lift_off_fraction": signals["dynamic_tire_load"][lo:].reshape(-1, 4, nsim) >= self.tire_load,
            "actuator_saturation_fraction": saturated[lo:].reshape(-1, 4, nsim),
        }
        for key, flags in outside.items():
            self.any_outside[key] += np.count_nonzero(flags.any(axis=1), axis=0)
        for name in ("heave_acc", "pitch_acc", "roll_acc"):
            self.body_sums[name + "2"] += _per_sim_sum(np.square(body[name][lo:]))
        for name in ("heave", "pitch", "roll"):
            np.maximum(self.body_peaks[name], np.max(np.abs(body[name][lo:]), axis=0), out=self.body_peaks[name])

    def result(self) -> dict[str, np.ndarray]:
        nsim = self.nsim
        per = {key: value.reshape(4, nsim) for key, value in self.struts.result().items()}
        per.update({key: value.reshape(4, nsim) for key, value in self.comfort.result().items()})
        count = max(self.nmetric, 1)
        body_sums, body_peaks = self.body_sums, self.body_peaks
        metrics: dict[str, np.ndarray] = {
            "heave_acc_rms": np.sqrt(body_sums["heave_acc2"] / count),
            "pitch_acc_rms": np.sqrt(body_sums["pitch_acc2"] / count),
            "roll_acc_rms": np.sqrt(body_sums["roll_acc2"] / count),
            "heave_peak": body_peaks["heave"],
            "pitch_peak": body_peaks["pitch"],
            "roll_peak": body_peaks["roll"],
        }
        heave_wk = self.heave_comfort.result()
        metrics.update({"heave_acc_wk_rms": heave_wk["sma_wk_rms"], "heave_vdv": heave_wk["vdv"],
                        "heave_crest_factor": heave_wk["crest_factor"]})
        for c, corner in enumerate(CORNERS):
            for key in COMFORT_KEYS:
                metrics[f"{key}_{corner}"] = per[key][c].copy()
            for key in ("sma_rms", "sws_rms", "sws_peak", "dtl_rms", "power_dissipated_mean",
                        "power_generated_mean", "power_load_mean", "power_coil_mean", *REGIME_KEYS):
                metrics[f"{key}_{corner}"] = per[key][c].copy()
        for key in REGIME_KEYS:  # overall: the time fraction with at least one corner outside
            metrics[key] = self.any_outside[key] / count
        for key in ("power_dissipated_mean", "power_generated_mean", "power_load_mean", "power_coil_mean"):
            metrics[key] = per[key][0] + per[key][1] + per[key][2] + per[key][3]
        return metrics


def _simulate(
    fcm: FullCarModel,
    stepper: Stepper,
    controller: Controller,
    config: RunConfig,
    roads: Sequence[TwoTrackRoad],
    road_index: np.ndarray,
    seeds: list[int],
    record: bool,
    progress: bool | None,
    sink: Callable[[Block], None] | None,
    rear_lag: float | None,
) -> Rollout:
    """The full car on the python engine: `regen_mj.rollout.simulate` over `FullCarCorners`."""
    return simulate(FullCarCorners(fcm, rear_lag), stepper, controller, config,
                    [(r.left, r.right) for r in roads], road_index, seeds, record, progress, sink)


def run_full_car(
    controller: Controller | None = None,
    config: RunConfig | None = None,
    params: FullCarParams | None = None,
    *,
    coherence: str = "iso",
    scenario: str = "iso",
    road: TwoTrackRoad | None = None,
    rear_lag: float | None = None,
    record: bool = True,
    progress: bool | None = None,
    sink: Callable[[Block], None] | None = None,
) -> Rollout:
    """One full-car rollout on an `MjData` (controller default: the passive dampers per axle;
    ``params`` default: `regen_mj.full_car.default_full_car`, the default vehicle's ELEMRD and bump
    stops on every corner; ``FullCarParams()`` is the paper's model).

    ``road`` overrides the tracks drawn from ``config.seed``; ``rear_lag`` [m] (default: the
    wheelbase) is how far behind the fronts the rears read the same tracks (0 for tests that want
    the rear on the front's road). ``sink`` gets every `Block` (signals named ``<signal>_<corner>``
    plus the body's heave, pitch, roll and their accelerations)."""
    config = config or RunConfig()
    params = params or default_full_car()
    check_timestep(config.dt, params)
    controller = controller if controller is not None else passive_controller(params)
    tracks = road if road is not None else make_track_streams(config, params, coherence=coherence,
                                                              scenario=scenario)
    shown_left, shown_right = _shown_tracks(tracks, sink)
    fcm = build_full_car(params, left=shown_left, right=shown_right, timestep=config.dt)
    return _simulate(fcm, SingleStepper(fcm), controller, config, [tracks], np.zeros(1, dtype=np.int64),
                     [config.seed], record, progress, sink, rear_lag)


def run_full_car_batch(
    controller: Controller | None = None,
    config: RunConfig | None = None,
    params: FullCarParams | None = None,
    *,
    seeds: Sequence[int] | None = None,
    nsim: int | None = None,
    nthread: int = 0,
    coherence: str = "iso",
    scenario: str = "iso",
    rear_lag: float | None = None,
    record: bool = False,
    progress: bool | None = None,
    sink: Callable[[Block], None] | None = None,
) -> Rollout:
    """Many full-car rollouts on `mujoco.batch.Batch`; simulation i equals `run_full_car` with
    ``seeds[i]`` bit for bit. Controller options may be arrays of 4 nsim (corner-major)."""
    config = config or RunConfig()
    params = params or default_full_car()
    check_timestep(config.dt, params)
    controller = controller if controller is not None else passive_controller(params)
    from .validate import batch_seeds

    seeds, unique, road_index = batch_seeds(seeds, nsim, config.seed)  # [1.7] is no seed
    roads = [make_track_streams(config, params, coherence=coherence, scenario=scenario, seed=s) for s in unique]
    shown_left, shown_right = _shown_tracks(roads[0], sink)
    fcm = build_full_car(params, left=shown_left, right=shown_right, timestep=config.dt)
    return _simulate(fcm, BatchStepper(fcm, len(seeds), nthread), controller, config, roads, road_index,
                     seeds, record, progress, sink, rear_lag)
