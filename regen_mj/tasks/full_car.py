"""The full-car domain: four ELEMRDs on a 7-DOF car, in the dm_control suite's shape.

`Physics` is the full car of `regen_mj.full_car.build_full_car` (models/full_car.xml with
models/corner.xml attached as fl, fr, rl, rr) stepped with the full-car engine's per-step protocol
(`regen_mj.full_car_rollout`): before every MuJoCo step the four strut forces come from
`regen_mj.strut.StrutDrive` over the four struts (the agent's four held commands, the current
deflections and velocities), the road heights under the four patches go to the tire actuators'
ctrl and the carrier mocap moves to x = u k dt + b. So a controller gives the same trajectory here
as in ``regen-mj run --model full_car`` (tests/test_tasks.py). Tasks: ``ride`` (a two-track ISO 8608
road with left/right coherence, redrawn every episode), ``roll_bump`` (a bump under the left
track) and ``pitch_step`` (a step under both tracks), the engine's scenarios at a time drawn
every episode. See docs/tasks.md.

Corner order everywhere: fl, fr, rl, rr (`regen_mj.full_car.CORNERS`); the action is the four
coil currents [A] in that order.
"""

from __future__ import annotations

import collections
import dataclasses
import math
from typing import Any

import mujoco
import numpy as np
from dm_control.mujoco import wrapper
from dm_control.rl import control

from ..analysis import road_input_power, stationary_rms
from ..full_car import (CORNERS, FullCarModel, FullCarParams, build_full_car, check_timestep,
                        default_full_car, track_field)
from ..full_car_rollout import (EVENT_DELAY, FullCarCorners, FullCarObservation, _CornerMap, _scenario_tracks,
                                make_tracks)
from ..params import ParameterError
from ..road import RoadProfile, RoadSpec
from ..road_tracks import TwoTrackRoad
from ..rollout import RunConfig
from . import arguments
from .corners import CornerPhysics
from .native_steps import NativeCornerPhysics
from .quarter_car import (DEFAULT_TIMESTEP, SuspensionTask, _environment, _environment_kwargs, _episode_config,
                          check_action, task_engine)
from .registry import TaggedTasks

RIDE_TIME_LIMIT = 10.0  # [s]
EVENT_TIME_LIMIT = 3.0  # roll_bump, pitch_step [s]
COHERENCES = ("iso", "none", "full")

MEASURED = (
    # per corner, (4,) in the order fl, fr, rl, rr:
    "body_acceleration",  # zs_c'' of the body point above the corner [m/s^2], over the last physics step
    "wheel_acceleration",  # zt_c'' [m/s^2], over the last physics step
    "suspension_deflection",  # zs_c - zt_c from static equilibrium [m]
    "suspension_velocity",  # v_c = zs_c' - zt_c' [m/s]
    "body_velocity",  # zs_c' [m/s]
    "wheel_velocity",  # zt_c' [m/s]
    # the body, (3,) as (heave, pitch, roll):
    "body_rates",  # z' [m/s], theta' [rad/s], phi' [rad/s] (an IMU's gyro and integrated accelerometer)
    "body_accelerations",  # z'' [m/s^2], theta'' [rad/s^2], phi'' [rad/s^2], over the last physics step
)
PRIVILEGED = (
    "tire_deflection",  # zt_c - zr_c from static equilibrium [m], (4,)
    "road_height",  # zr_c under each contact patch [m], (4,)
    "body_position",  # zs_c from static equilibrium [m], (4,)
    "body_pose",  # heave z [m], pitch theta [rad], roll phi [rad], (3,)
)
REWARD_TERMS = ("comfort", "attitude", "road_holding", "energy")
DEFAULT_REWARD_WEIGHTS = {"comfort": 0.3, "attitude": 0.15, "road_holding": 0.45, "energy": 0.1}

SUITE = TaggedTasks()


class Physics(CornerPhysics):
    """The full car with its four strut drives. Accessors return copies [SI].

    The vehicle-independent part (strut drive, held commands, the episode's road lookup and start
    state, the action spec) is `regen_mj.tasks.corners.CornerPhysics`, shared with the quarter car.

    Build with `Physics.from_params`. ``set_command`` holds the agent's four commands; ``step(n)``
    runs n MuJoCo steps, each preceded by what `regen_mj.full_car_rollout` does before its step
    (strut forces into the ``<c>_elemrd`` actuators, road heights into the ``<c>_tire`` ones, the
    carrier to x = u k dt + b). Step k is an integer, so x and t are u k dt and k dt exactly.
    Accelerations belong to the last physics step (qacc at the state before it), as in the engine.
    """

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_params(cls, params: FullCarParams | None = None, *, road: TwoTrackRoad, speed: float,
                    timestep: float = DEFAULT_TIMESTEP, action: str = "current",
                    rear_lag: float | None = None, engine: str | None = None) -> Physics:
        """Compile the full car over ``road`` (its grid fixes the heightfield) at ``speed`` [m/s].

        ``action``: "current" (four coil currents [A]) or "force" (four ideal strut forces [N], no
        ELEMRD). ``rear_lag`` [m]: how far behind the fronts the rears read the tracks (default the
        wheelbase, as in the engine). ``engine`` (`regen_mj.tasks.quarter_car.task_engine`):
        "native" gives a `NativePhysics`, "python" this class."""
        check_action(action)
        arguments.positive(speed, "speed", "m/s")
        params = params or default_full_car()
        native = task_engine(action, engine, params) == "native"
        if native and not issubclass(cls, NativePhysics):
            return NativePhysics.from_params(params, road=road, speed=speed, timestep=timestep, action=action,
                                             rear_lag=rear_lag, engine="native")
        check_timestep(timestep, params)
        if rear_lag is not None and not arguments.is_real(rear_lag):
            raise ParameterError(f"rear_lag = {rear_lag!r} m: accepted range is a finite number >= 0")
        lag = params.body.wheelbase if rear_lag is None else float(rear_lag)
        if not (math.isfinite(lag) and lag >= 0):
            raise ParameterError(f"rear_lag = {rear_lag!r} m: accepted range is a finite number >= 0")
        if native:
            from ..native import build_native_full_car
            from ..plugin.laws import NativeLaw

            law = NativeLaw.of("current", 1)
            fcm = build_native_full_car(params, [(road.left, road.right)], float(speed), timestep,
                                        [law] * len(CORNERS), rear_lag=lag)
        else:
            fcm = build_full_car(params, left=road.left, right=road.right, timestep=timestep)
        physics = cls.from_model(wrapper.MjModel(fcm.model))
        physics._configure(fcm, float(speed), action, lag)
        physics.start_episode(road)
        return physics

    def _configure(self, fcm: FullCarModel, speed: float, action: str, lag: float) -> None:
        self._fcm = fcm
        self._lag = lag
        self._setup_struts(FullCarCorners(fcm, lag), speed, action)
        params = fcm.params
        self._kt = params.per_corner("tire_stiffness")  # (4,) [N/m]
        self._corner_map = _CornerMap(-params.corner_x, params.corner_y, 1)
        self._body_acc3 = np.zeros(3)  # heave, pitch, roll accelerations of the last physics step
        self._records: dict[str, np.ndarray] = {}
        self._hfield = mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_HFIELD, "road")
        self._road_geom = mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_GEOM, "road")
        self._bind()

    def _bind(self) -> None:
        """Live (1, ...) views on mjData, the layout of the engine's single stepper."""
        raw = self.data.ptr
        f = self._fcm
        self._raw = raw
        self._qpos = raw.qpos[None, :]
        self._qvel = raw.qvel[None, :]
        self._qacc = raw.qacc[None, :]
        self._ctrl = raw.ctrl[None, :]
        self._mocap_x = raw.mocap_pos[None, :, :][:, f.carrier_mocap, :1]
        ib, db = f.body_qpos, f.body_dof
        consecutive = lambda idx: slice(int(idx[0]), int(idx[0]) + 3) if list(idx) == list(range(idx[0], idx[0] + 3)) else idx  # noqa: E731
        self._body_q, self._body_d = consecutive(ib), consecutive(db)
        # The engine's observation, filled in place (FullCarLQR reads qpos, qvel and nsim too).
        strut = lambda: np.zeros(4)  # noqa: E731
        o = FullCarObservation(body_position=strut(), suspension_deflection=strut(),
                               suspension_velocity=strut(), body_velocity=strut(),
                               body_acceleration=strut(), road_height=strut())
        o.qpos, o.qvel, o.nsim, o.time = self._qpos, self._qvel, 1, 0.0
        self._observation = o
        self._o = {name: getattr(o, name).reshape(4, 1) for name in (
            "body_position", "suspension_deflection", "suspension_velocity", "body_velocity",
            "body_acceleration", "road_height")}

    def copy(self, share_model: bool = False) -> Physics:
        """A copy with its own mjData, strut state, road and episode position."""
        new = super().copy(share_model=share_model)
        new._configure(self._fcm, self._speed, self._drive.output, self._lag)
        self._copy_struts_to(new)
        new._body_acc3[:] = self._body_acc3
        for name, value in self._o.items():
            new._o[name][:] = value
        new._observation.time = self._observation.time
        new._records = {k: v.copy() for k, v in self._records.items()}
        return new

    # -- episode -------------------------------------------------------------------------------
    def start_episode(self, road: TwoTrackRoad) -> None:
        """The engine's start over ``road``: keyframe, body plane through the four road heights at
        t = 0 (`regen_mj.full_car_rollout.start_pose`), no velocity, no current; heightfield refilled."""
        f = self._fcm
        model = self.model.ptr
        tf = track_field(road.left, road.right)
        nrow, ncol = int(model.hfield_nrow[self._hfield]), int(model.hfield_ncol[self._hfield])
        if tf.data.shape != (nrow, ncol):
            raise ParameterError(f"road of {tf.data.shape[1]} samples: accepted is this task's grid of {ncol}")
        adr = int(model.hfield_adr[self._hfield])
        model.hfield_data[adr:adr + nrow * ncol] = tf.data.ravel()
        model.hfield_size[self._hfield] = [tf.half_length, 1.5 * f.params.body.track_front, tf.elevation, 0.05]
        model.geom_pos[self._road_geom] = [tf.x_center, 0.0, tf.base]
        if self._contexts is not None:  # a renderer holds the old heightfield
            with self._contexts.gl.make_current() as ctx:
                ctx.call(mujoco.mjr_uploadHField, model, self._contexts.mujoco.ptr, self._hfield)

        # The engine's road lookup over every step the road covers (rears at x_k = u k dt, fronts
        # at x_k + lag; corners read left, right, left, right: `FullCarCorners`), its start state.
        self._episode_road(road)
        self._start_state()
        self._body_acc3[:] = 0.0
        self._o["body_acceleration"][:] = 0.0
        self._records = {}
        self._fill_observation(0)

    def _tracks(self, road: TwoTrackRoad) -> tuple[RoadProfile, RoadProfile]:
        return (road.left, road.right)

    def _fill_observation(self, k: int) -> None:
        """The engine's observation at step k from the current state (same operations)."""
        f, o = self._fcm, self._o
        o["road_height"][:, 0] = self._road_heights[k]
        self._observation.time = k * self._dt
        o["suspension_deflection"][:] = self._qpos[:, f.suspension_qpos].T
        o["suspension_velocity"][:] = self._qvel[:, f.suspension_dof].T
        self._corner_map(self._qpos[:, self._body_q], o["body_position"])
        self._corner_map(self._qvel[:, self._body_d], o["body_velocity"])

    # -- stepping ------------------------------------------------------------------------------
    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps with the held commands, the forces recomputed before each."""
        nstep = int(nstep)
        k0 = self._first_step(nstep)
        f = self._fcm
        ie, it, db = f.elemrd_actuator, f.tire_actuator, f.body_dof
        model, raw, drive, command = self.model.ptr, self._raw, self._drive, self._command
        ctrl, qacc, mocap_x = self._ctrl, self._qacc, self._mocap_x
        o, x_cg = self._o, f.params.body.cg_to_rear_axle
        deflection = self._observation.suspension_deflection
        velocity = self._observation.suspension_velocity
        rec = {name: np.empty((nstep, 4)) for name in ("suspension_deflection", "suspension_velocity",
                                                      "body_position", "road_height", "force",
                                                      "yield_force", "current", "generator_current")}
        rec["body_accelerations"] = np.empty((nstep, 3))
        rec_e, chain = self._energy_buffer_for(nstep), drive.chain  # the self-powered loop's signals
        with self.check_invalid_state():
            for i in range(nstep):
                k = k0 + i
                self._fill_observation(k)
                force = drive.step(command, deflection, velocity)
                ctrl[:, ie] = force.reshape(4, 1).T
                ctrl[:, it] = o["road_height"].T
                mocap_x[:, 0] = self._travel[k] + x_cg
                rec["suspension_deflection"][i] = deflection
                rec["suspension_velocity"][i] = velocity
                rec["body_position"][i] = self._observation.body_position
                rec["road_height"][i] = self._observation.road_height
                rec["force"][i] = force
                rec["yield_force"][i] = drive.yield_force
                rec["current"][i] = drive.current
                rec["generator_current"][i] = drive.generator_current
                if chain is not None:
                    rec_e[i] = chain.signals
                mujoco.mj_step(model, raw)
                self._body_acc3[:] = qacc[0, db]
                self._sus_acc[:] = qacc[0, f.suspension_dof]
                self._corner_map(qacc[:, self._body_d], o["body_acceleration"])
                rec["body_accelerations"][i] = self._body_acc3
        self._force[:] = force
        self._step_index = k0 + nstep
        self._fill_observation(self._step_index)  # what a policy sees before the next step
        self._records = rec

    def last_interval(self) -> dict[str, np.ndarray]:
        """Signals of each physics sub-step of the last ``step`` call [SI], as the engine logs them.

        (n, 4) per corner: suspension_deflection, suspension_velocity, road_height, force,
        coil_current, dynamic_tire_load Kt (zs_c - x_c - zr_c), power_load i^2 Ra (the
        engine's ``power_load``); (n, 3): body_accelerations (heave, pitch, roll); with the
        self-powered loop also its signals (`regen_mj.energy.SIGNALS`, (n, 4)), and power_load
        is the loop's Ra q2 / dt, as in the engine's log. Empty before the first step."""
        r = self._records
        if not r:
            return {k: np.zeros((0, 4)) for k in ("suspension_deflection", "suspension_velocity", "road_height",
                                                  "force", "coil_current", "dynamic_tire_load")} | {
                "body_accelerations": np.zeros((0, 3)), **self._energy_interval(np.zeros((0, 4)))}
        x, v = r["suspension_deflection"], r["suspension_velocity"]
        if self._elemrd is None:
            power = np.zeros_like(v)
        else:
            state = r["generator_current"] if self._drive.inductive else None
            power = self._elemrd.damping_parts(x, v, r["yield_force"], state)[2]
        return {
            "suspension_deflection": x.copy(),
            "suspension_velocity": v.copy(),
            "road_height": r["road_height"].copy(),
            "force": r["force"].copy(),
            "coil_current": r["current"].copy(),
            "dynamic_tire_load": self._kt * (r["body_position"] - x - r["road_height"]),
            "power_load": power,
            "body_accelerations": r["body_accelerations"].copy(),
            **self._energy_interval(power),  # self-powered: the loop's signals, its power_load
        }

    def reward_signals(self) -> np.ndarray:
        """(11, n) C-contiguous, what the reward reads of each sub-step of the last ``step`` call:
        heave, pitch, roll accelerations, then DTL [N] and load power [W] of fl fr rl rr (as in
        `last_interval`); (11, 0) before the first step."""
        s = self.last_interval()
        return np.ascontiguousarray(np.concatenate(
            (s["body_accelerations"], s["dynamic_tire_load"], s["power_load"]), axis=1).T)

    # -- what the controllers of regen_mj.control see -------------------------------------------
    def controller_observation(self) -> FullCarObservation:
        """The `FullCarObservation` the engine gives at this step (4 struts, corner-major; live)."""
        return self._observation

    # -- named accessors -----------------------------------------------------------------------
    @property
    def params(self) -> FullCarParams:
        return self._fcm.params

    def body_pose(self) -> np.ndarray:
        """Heave z [m], pitch theta [rad], roll phi [rad] from static equilibrium, (3,)."""
        return self._qpos[0, self._fcm.body_qpos].copy()

    def body_rates(self) -> np.ndarray:
        """z' [m/s], theta' [rad/s], phi' [rad/s], (3,)."""
        return self._qvel[0, self._fcm.body_dof].copy()

    def body_accelerations(self) -> np.ndarray:
        """z'' [m/s^2], theta'' [rad/s^2], phi'' [rad/s^2] over the last physics step, (3,)."""
        return self._body_acc3.copy()

    def body_position(self) -> np.ndarray:
        """zs_c of the body point above each corner [m], (4,)."""
        return self._observation.body_position.copy()

    def body_velocity(self) -> np.ndarray:
        """zs_c' [m/s], (4,)."""
        return self._observation.body_velocity.copy()

    def body_acceleration(self) -> np.ndarray:
        """zs_c'' over the last physics step [m/s^2], (4,); zero at the start of an episode."""
        return self._observation.body_acceleration.copy()

    def suspension_deflection(self) -> np.ndarray:
        """SWS zs_c - zt_c from static equilibrium [m], (4,)."""
        return self._observation.suspension_deflection.copy()

    def suspension_velocity(self) -> np.ndarray:
        """v_c = zs_c' - zt_c' [m/s], (4,)."""
        return self._observation.suspension_velocity.copy()

    def wheel_velocity(self) -> np.ndarray:
        """zt_c' [m/s], (4,)."""
        return self._observation.body_velocity - self._observation.suspension_velocity

    def wheel_acceleration(self) -> np.ndarray:
        """zt_c'' over the last physics step [m/s^2], (4,)."""
        return self._observation.body_acceleration - self._sus_acc

    def road_height(self) -> np.ndarray:
        """zr_c under each contact patch now [m], (4,)."""
        return self._road_heights[self._step_index].copy()

    def tire_deflection(self) -> np.ndarray:
        """zt_c - zr_c from static equilibrium [m], (4,); positive when the tire unloads."""
        o = self._observation
        return o.body_position - o.suspension_deflection - self._road_heights[self._step_index]

    def dynamic_tire_load(self) -> np.ndarray:
        """DTL Kt (zt_c - zr_c) [N], (4,)."""
        return self._kt * self.tire_deflection()



class NativePhysics(NativeCornerPhysics, Physics):
    """The full car on the native engine: a task step is ctrl plus one `mujoco.rollout` call.

    The model is `regen_mj.native.build_native_full_car` with every corner's ``<c>_elemrd`` plugin
    on the law ``current`` (ctrl is the coil current: clipped to [0, I_max], then the coil, MR and
    winding dynamics and the force law in C) and its ``<c>_tire`` plugin reading its track of the
    chassis's ``road_profile`` numeric (the episode's two tracks, refilled in place each episode;
    the fronts ``rear_lag`` ahead). ``step(n)`` writes the four held currents into ctrl and runs
    the n sub-steps in MuJoCo's own loop on this physics' mjData (`regen_mj.tasks.native_steps`,
    shared with the quarter car); `last_interval` and the reward read the recorded sub-steps (the
    plugins' step signals, force sensors, body accelerations). The carrier mocap (drawing only)
    moves once per agent step. The accessors and the controllers' `FullCarObservation` are those
    of `Physics`, filled after each step.
    """

    def _configure(self, fcm: FullCarModel, speed: float, action: str, lag: float) -> None:
        super()._configure(fcm, speed, action, lag)
        self._setup_native()
        n = self._native
        self._reward_columns = np.concatenate((n.body_accel_columns, n.dtl_columns, n.pload_columns))

    def _after_native_step(self, k: int) -> None:
        qacc = self._qacc  # the last sub-step's (rollout leaves it in mjData)
        self._body_acc3[:] = qacc[0, self._fcm.body_dof]
        self._corner_map(qacc[:, self._body_d], self._o["body_acceleration"])
        self._fill_observation(k)  # what a policy sees before the next step

    def last_interval(self) -> dict[str, np.ndarray]:
        """As `Physics.last_interval`, read from the recorded sub-steps (the plugins' step signals
        Kt (zs_c - x_c - zr_c), i^2 Ra, the coil currents and body accelerations; the force sensors)."""
        n = self._native
        if not n.recorded:
            return super().last_interval()
        k = self._step_index
        return {
            "suspension_deflection": n.before(n.qpos_columns),
            "suspension_velocity": n.before(n.qvel_columns),
            "road_height": self._road_heights[k - n.recorded:k].copy(),
            "force": n.force(),
            "coil_current": n.columns(n.coil_columns),
            "dynamic_tire_load": n.columns(n.dtl_columns),
            "power_load": n.columns(n.pload_columns),
            "body_accelerations": n.columns(n.body_accel_columns),
            **self._energy_interval(n.columns(n.pload_columns)),
        }

    def reward_signals(self) -> np.ndarray:
        """As `Physics.reward_signals`, gathered from the recorded plugin states at once."""
        if not self._native.recorded:
            return np.zeros((11, 0))
        return np.ascontiguousarray(self._native.columns(self._reward_columns).T)


class FullCarTask(SuspensionTask):
    """Common part of the full-car tasks: four commands, observations, reward.

    Reward per control step, in [0, 1], the weighted sum of four terms, each averaged over the
    physics sub-steps of the step (`Physics.last_interval`):

    * comfort = exp(-(z'' / a_s)^2 / 2), z'' the heave acceleration [m/s^2];
    * attitude = exp(-((theta'' / p_s)^2 + (phi'' / r_s)^2) / 4), the geometric mean of the pitch
      and roll terms [rad/s^2];
    * road_holding = the mean over the four corners of exp(-(DTL_c / F_s)^2 / 2) [N];
    * energy = min(P / P_s, 1), P the power into the four generators' loads [W] (0 for "force").

    Weights default to comfort 0.3, attitude 0.15, road_holding 0.45, energy 0.1. Parameters as
    in `regen_mj.tasks.quarter_car.SuspensionTask` (``random``, ``privileged``, ``road_seed``,
    ``reward_weights``); the privileged observations are tire_deflection, road_height,
    body_position (per corner) and body_pose.
    """

    measured_keys = MEASURED
    privileged_keys = PRIVILEGED
    reward_term_names = REWARD_TERMS
    default_reward_weights = DEFAULT_REWARD_WEIGHTS
    scale_names = ("comfort_scale", "pitch_scale", "roll_scale", "holding_scale", "power_scale")
    roads = 4  # road-sized arrays of an episode, as ``regen-mj episode`` counts them (two tracks)

    def __init__(self, *, scales: dict[str, float], **kwargs: Any):
        missing = [name for name in self.scale_names if name not in scales]
        unknown = sorted(set(scales) - set(self.scale_names))
        if missing or unknown:
            raise ParameterError(f"scales {', '.join(missing + unknown)}: accepted (and required) are "
                                 f"{', '.join(self.scale_names)}")
        super().__init__(scales=scales, **kwargs)

    def make_road(self, seed: int) -> TwoTrackRoad:  # pragma: no cover - abstract
        raise NotImplementedError

    def reward_terms(self, physics: Physics) -> collections.OrderedDict:
        """Each reward term in [0, 1] over the last control step (zeros before the first step)."""
        s = physics.reward_signals()  # (11, n): heave, pitch, roll accelerations, DTL (4), load power (4)
        n = s.shape[1]
        if n == 0:
            return collections.OrderedDict((k, 0.0) for k in REWARD_TERMS)
        sc = self.scales
        scaled = s[:7] / np.array([[sc["comfort_scale"]], [sc["pitch_scale"]], [sc["roll_scale"]]]
                                  + [[sc["holding_scale"]]] * 4)
        square = scaled * scaled
        power = s[7:].sum(axis=0) / sc["power_scale"]
        return collections.OrderedDict((
            ("comfort", float(np.exp(-0.5 * square[0]).sum()) / n),
            ("attitude", float(np.exp(-0.25 * (square[1] + square[2])).sum()) / n),
            ("road_holding", float(np.exp(-0.5 * square[3:]).sum()) / (4 * n)),
            ("energy", float(np.minimum(np.maximum(power, 0.0), 1.0).sum()) / n),
        ))


def _attitude_scales(params: FullCarParams, comfort: float) -> dict[str, float]:
    """Pitch and roll scales [rad/s^2]: the angular accelerations that move an axle (half the
    wheelbase away) or a side (half the front track away) by the heave scale ``comfort``."""
    return {"pitch_scale": comfort / (0.5 * params.body.wheelbase),
            "roll_scale": comfort / (0.5 * params.body.track_front)}


class Ride(FullCarTask):
    """Ride on a two-track ISO 8608 road with left/right ``coherence``, redrawn every episode.

    The episode's road is exactly the road of ``regen-mj run --model full_car --seed S
    --track-coherence C`` for the same speed, duration (the time limit), timestep and road options
    (`regen_mj.full_car_rollout.make_tracks`), with S = ``task.road_seed``.
    Reward scales (defaults): a_s and F_s are the means over the two axles of the exact
    stationary RMS of SMA and DTL of each axle's passive quarter car (`FullCarParams.quarter_car`,
    `regen_mj.analysis.stationary_rms`); p_s = a_s / (L / 2), r_s = a_s / (T_f / 2); P_s is the
    sum over the four wheels of the mean power the road puts into each,
    pi^2 Kt Gd(n0) n0^2 u (`regen_mj.analysis.road_input_power`).
    """

    def __init__(self, config: RunConfig, params: FullCarParams, coherence: str, **kwargs: Any):
        arguments.check_episode(config, self.roads, "full_car/ride")
        if not (isinstance(coherence, str) and coherence in COHERENCES):
            raise ParameterError(f"coherence = {coherence!r}: accepted are {', '.join(COHERENCES)}")
        self.config, self.params, self.coherence = config, params, coherence
        given = arguments.given_scales(kwargs.pop("scales", None), self.scale_names)
        cars = [params.quarter_car(axle).car for axle in ("front", "rear")]

        def defaults() -> dict[str, float]:
            out = {}
            if "comfort_scale" not in given or "holding_scale" not in given:
                ref = [stationary_rms(car, car.passive_damping, config.road, config.speed) for car in cars]
                out.update(comfort_scale=0.5 * (ref[0].sma_rms + ref[1].sma_rms),
                           holding_scale=0.5 * (ref[0].dtl_rms + ref[1].dtl_rms))
            if "power_scale" not in given:
                out["power_scale"] = 2.0 * sum(road_input_power(car, config.road, config.speed) for car in cars)
            return out

        scales = arguments.derived_scales(given, defaults, config.speed)
        for key, value in _attitude_scales(params, scales["comfort_scale"]).items():
            scales.setdefault(key, value)
        super().__init__(scales=scales, **kwargs)

    def make_road(self, seed: int) -> TwoTrackRoad:
        return make_tracks(self.config, self.params, coherence=self.coherence, seed=seed)


class Event(FullCarTask):
    """One of the engine's deterministic scenarios, met at a time drawn every episode.

    ``scenario`` "roll-bump" (a raised-cosine bump under the left track) or "pitch-step" (a ramped
    step under both tracks), as `regen_mj.full_car_rollout` builds them; the fronts meet it at
    t_e drawn uniformly from ``event_range`` [s] (so a policy must react to what it measures):
    the road of ``regen-mj run --model full_car --scenario S --warmup (t_e - 0.5)``.
    Reward scales (defaults): a_s = 2 m/s^2, p_s and r_s from a_s as in `Ride`, F_s = 1000 N,
    P_s = 400 W (100 W a wheel: the quarter-car bump task's orders of magnitude).
    """

    def __init__(self, config: RunConfig, params: FullCarParams, scenario: str,
                 event_range: tuple[float, float], **kwargs: Any):
        arguments.check_episode(config, self.roads, "full_car/" + scenario.replace("-", "_"))
        lo, hi = arguments.pair(event_range, "event_range", "s")
        if not (EVENT_DELAY <= lo <= hi < config.duration):
            raise ParameterError(f"event_range = {event_range!r} s: accepted is {EVENT_DELAY:g} <= low <= high "
                                 f"< the time limit ({config.duration:g} s)")
        self.config, self.params, self.scenario, self.event_range = config, params, scenario, (lo, hi)
        scales = arguments.given_scales(kwargs.pop("scales", None), self.scale_names)
        scales.setdefault("comfort_scale", 2.0)
        for key, value in _attitude_scales(params, scales["comfort_scale"]).items():
            scales.setdefault(key, value)
        scales.setdefault("holding_scale", 1000.0)
        scales.setdefault("power_scale", 400.0)
        super().__init__(scales=scales, **kwargs)
        self.event_time: float | None = None  # t_e of the current episode [s]

    def make_road(self, seed: int) -> TwoTrackRoad:
        rng = np.random.default_rng(seed)
        lo, hi = self.event_range
        self.event_time = float(rng.uniform(lo, hi)) if hi > lo else lo
        return event_tracks(self.config, self.params, self.scenario, self.event_time)


def event_tracks(config: RunConfig, params: FullCarParams, scenario: str, event_time: float) -> TwoTrackRoad:
    """The engine's ``scenario`` road with the fronts meeting the event at ``event_time`` [s]."""
    return _scenario_tracks(scenario, dataclasses.replace(config, warmup=event_time - EVENT_DELAY), params)


def _config(time_limit: float, speed: float, timestep: float, road: RoadSpec | None,
            road_spacing: float | None) -> RunConfig:
    return _episode_config(time_limit, speed, timestep, road, road_spacing)


def _params(params: Any) -> FullCarParams:
    if params is None:
        return default_full_car()
    if not isinstance(params, FullCarParams):
        raise ParameterError(f"params = {params!r}: accepted is None or a regen_mj.full_car.FullCarParams")
    return params


def _checked_build(config: RunConfig, params: FullCarParams, action: Any, engine: Any,
                   environment_kwargs: Any) -> dict[str, Any]:
    """As `regen_mj.tasks.quarter_car._checked_build`, for the full car's modes."""
    task_engine(action, engine)
    check_timestep(config.dt, params)
    return _environment_kwargs(environment_kwargs, config.duration, config.dt)


def _make(task: FullCarTask, params: FullCarParams, road: TwoTrackRoad, speed: float, timestep: float,
          action: str, time_limit: float, environment_kwargs: dict[str, Any],
          engine: str | None) -> control.Environment:
    physics = Physics.from_params(params, road=road, speed=speed, timestep=timestep, action=action, engine=engine)
    return _environment(physics, task, time_limit, environment_kwargs)


@SUITE.add("benchmarking")
def ride(time_limit: float = RIDE_TIME_LIMIT, random: Any = None, *, road_class: str = "C",
         speed: float = 20.0, coherence: str = "iso", road: RoadSpec | None = None,
         road_spacing: float | None = None, timestep: float = DEFAULT_TIMESTEP,
         params: FullCarParams | None = None, action: str = "current", privileged: bool = False,
         road_seed: int | None = None, reward_weights: dict[str, float] | None = None,
         scales: dict[str, float] | None = None,
         environment_kwargs: dict[str, Any] | None = None, engine: str | None = None) -> control.Environment:
    """The full-car ride task: a two-track ISO 8608 road of ``road_class`` (or ``road``) at ``speed``.

    ``coherence``: "iso" (Loehe-Zehelein left/right coherence), "none" or "full". ``scales`` may
    set comfort_scale [m/s^2], pitch_scale, roll_scale [rad/s^2], holding_scale [N],
    power_scale [W]. ``engine``: "native" (default for the current action: `NativePhysics`) or
    "python" (`Physics`), as for the quarter car (`regen_mj.tasks.quarter_car.task_engine`).
    See `Ride` and `FullCarTask`."""
    params = _params(params)
    if road is not None and not isinstance(road, RoadSpec):
        raise ParameterError(f"road = {road!r}: accepted is None or a regen_mj.road.RoadSpec")
    spec = road if road is not None else RoadSpec(road_class=road_class)
    config = _config(time_limit, speed, timestep, spec, road_spacing)
    environment_kwargs = _checked_build(config, params, action, engine, environment_kwargs)
    task = Ride(config, params, coherence, random=random, privileged=privileged, road_seed=road_seed,
                reward_weights=reward_weights, scales=scales)
    return _make(task, params, make_tracks(config, params, coherence=coherence, seed=0), speed, timestep,
                 action, time_limit, environment_kwargs, engine)


def _event_task(scenario: str, time_limit: float, random: Any, speed: float,
                event_range: tuple[float, float], road_spacing: float | None, timestep: float,
                params: FullCarParams | None, action: str, privileged: bool, road_seed: int | None,
                reward_weights: dict[str, float] | None, scales: dict[str, float] | None,
                environment_kwargs: dict[str, Any] | None, engine: str | None) -> control.Environment:
    params = _params(params)
    config = _config(time_limit, speed, timestep, None, road_spacing)
    environment_kwargs = _checked_build(config, params, action, engine, environment_kwargs)
    task = Event(config, params, scenario, event_range, random=random, privileged=privileged,
                 road_seed=road_seed, reward_weights=reward_weights, scales=scales)
    road = event_tracks(config, params, scenario, task.event_range[0])
    return _make(task, params, road, speed, timestep, action, time_limit, environment_kwargs, engine)


@SUITE.add("benchmarking")
def roll_bump(time_limit: float = EVENT_TIME_LIMIT, random: Any = None, *, speed: float = 10.0,
              event_range: tuple[float, float] = (0.5, 1.5), road_spacing: float | None = None,
              timestep: float = DEFAULT_TIMESTEP, params: FullCarParams | None = None,
              action: str = "current", privileged: bool = False, road_seed: int | None = None,
              reward_weights: dict[str, float] | None = None, scales: dict[str, float] | None = None,
              environment_kwargs: dict[str, Any] | None = None, engine: str | None = None) -> control.Environment:
    """A 5 cm raised-cosine bump, 1 m long, under the left track only, met at a random time in
    ``event_range`` [s] (the engine's ``roll-bump``); ``engine`` as in `ride`. See `Event`."""
    return _event_task("roll-bump", time_limit, random, speed, event_range, road_spacing, timestep, params,
                       action, privileged, road_seed, reward_weights, scales, environment_kwargs, engine)


@SUITE.add("benchmarking")
def pitch_step(time_limit: float = EVENT_TIME_LIMIT, random: Any = None, *, speed: float = 10.0,
               event_range: tuple[float, float] = (0.5, 1.5), road_spacing: float | None = None,
               timestep: float = DEFAULT_TIMESTEP, params: FullCarParams | None = None,
               action: str = "current", privileged: bool = False, road_seed: int | None = None,
               reward_weights: dict[str, float] | None = None, scales: dict[str, float] | None = None,
               environment_kwargs: dict[str, Any] | None = None, engine: str | None = None) -> control.Environment:
    """A 2 cm step (ramped over 5 cm) under both tracks, met by the fronts at a random time in
    ``event_range`` [s] and by the rears L / u later (the engine's ``pitch-step``); ``engine`` as in
    `ride`. See `Event`."""
    return _event_task("pitch-step", time_limit, random, speed, event_range, road_spacing, timestep, params,
                       action, privileged, road_seed, reward_weights, scales, environment_kwargs, engine)


__all__ = ["CORNERS", "MEASURED", "PRIVILEGED", "REWARD_TERMS", "Physics", "NativePhysics", "FullCarTask", "Ride", "Event",
           "event_tracks", "ride", "roll_bump", "pitch_step"]
