"""The quarter-car domain: ELEMRD suspension tasks in the dm_control suite's shape.

Two physics, one behaviour: the command the agent sets (coil current [A], or a strut force [N])
is held over the control step while the ELEMRD force and the road height under the contact patch
follow the state every MuJoCo step.

* `NativePhysics` (the default for the coil-current action, ``engine="native"``): the quarter car
  of the native engine (`regen_mj.native`, docs/native.md) with the ``elemrd`` plugin's law
  ``current``: a task step writes the held current into ctrl and runs its physics sub-steps in one
  `mujoco.rollout` call on the task's own mjData; the ELEMRD force (plugin) and the road (tire
  plugin, the episode's profile in the model) need no Python per physics step. A controller gives
  the trajectory of ``regen-mj run --engine native``.
* `Physics` (``engine="python"``, and the force action, which has no plugin law): the numpy
  engine's protocol before every sub-step (`regen_mj.rollout`), bit for bit
  ``regen-mj run --engine python``.

Tasks: ``ride`` (an ISO 8608 road, redrawn every episode) and ``bump`` (a cosine bump at a random
distance). See docs/tasks.md.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np
from dm_control.mujoco import wrapper
from dm_control.rl import control
from dm_env import specs

from ..analysis import road_input_power, stationary_rms
from ..control import Observation, RoadAhead
from ..model import QuarterCarModel, build_quarter_car, refill_road
from ..params import ParameterError, VehicleParams, default_vehicle
from ..road import ROAD_MARGIN, RoadProfile, RoadSpec
from ..rollout import QuarterCarCorners, RunConfig, make_road
from ..strut import OUTPUTS
from . import arguments
from .corners import CornerPhysics
from .native_steps import NativeCornerPhysics
from .registry import TaggedTasks

ENGINES = ("native", "python")

DEFAULT_TIMESTEP = 5e-4  # physics timestep [s], the rollout engine's default (docs/simulation.md)
DEFAULT_CONTROL_TIMESTEP = 5e-3  # agent step [s]: 10 physics steps, 200 Hz
RIDE_TIME_LIMIT = 10.0  # [s]
BUMP_TIME_LIMIT = 3.0  # [s]
ROAD_SEED_HIGH = 2**31 - 1  # episode road seeds are drawn from [0, ROAD_SEED_HIGH)

MEASURED = (
    "body_acceleration",  # zs'' [m/s^2], over the last physics step (accelerometer, gravity removed)
    "wheel_acceleration",  # zt'' [m/s^2], over the last physics step
    "suspension_deflection",  # zs - zt from static equilibrium [m]
    "suspension_velocity",  # v = zs' - zt' [m/s]
    "body_velocity",  # zs' [m/s] (integrated body accelerometer)
    "wheel_velocity",  # zt' [m/s] (integrated wheel accelerometer)
)
PRIVILEGED_PREFIX = "privileged/"
PRIVILEGED = (
    "tire_deflection",  # zt - zr from static equilibrium [m]
    "road_height",  # zr under the contact patch [m]
    "body_position",  # zs from static equilibrium [m]
)
SELF_POWERED = (  # observed with a self-powered vehicle ([elemrd.energy]), per corner, after MEASURED
    "store_voltage",  # the store's voltage V after the last physics step [V]
    "coil_demand_met",  # fraction of the last agent step's sub-steps the store met the coil demand [-]
)
REWARD_TERMS = ("comfort", "road_holding", "energy")
SCALES = ("comfort_scale", "holding_scale", "power_scale")  # the reward's scales (task_kwargs scales)
ROADS = 2  # road-sized arrays an episode holds (profile, per-step lookup), for limits.check_rollout
DEFAULT_REWARD_WEIGHTS = {"comfort": 0.45, "road_holding": 0.45, "energy": 0.1}

SUITE = TaggedTasks()


class Physics(CornerPhysics):
    """The quarter car with its strut drive. Accessors return (1,) arrays [SI], copies.

    The vehicle-independent part (strut drive, held command, the episode's road lookup and start
    state, the action spec) is `regen_mj.tasks.corners.CornerPhysics`, shared with the full car.

    Build with `Physics.from_vehicle`. ``set_command`` holds the agent's command; ``step(n)``
    runs n MuJoCo steps, each one preceded by what `regen_mj.rollout` does before its mj_step:
    road height under the patch into the tire actuator's ctrl, the carrier mocap to x = u k dt,
    the strut force from `regen_mj.strut.StrutDrive` (held command, current state) into the
    ``elemrd`` actuator. Step k is counted as an integer so x and t are u k dt and k dt exactly.

    As in the rollout engine, accelerations belong to the last physics step (MuJoCo's qacc at the
    state before it), and derived mjData fields (xpos, sensordata) describe the state before the
    last sub-step; call ``forward()`` before rendering if 0.5 ms matters.
    """

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_vehicle(cls, vehicle: VehicleParams | None = None, *, road: RoadProfile, speed: float,
                     timestep: float = DEFAULT_TIMESTEP, action: str = "current",
                     engine: str | None = None) -> Physics:
        """Compile the quarter car over ``road`` (its grid fixes the heightfield) at ``speed`` [m/s].

        ``action``: "current" (the ELEMRD coil current [A]) or "force" (an ideal strut force [N],
        no ELEMRD: the passive reference damper and other ``output = "force"`` controllers).
        ``engine`` (`task_engine`): "native" gives a `NativePhysics`, "python" this class.
        """
        check_action(action)
        arguments.positive(speed, "speed", "m/s")
        native = task_engine(action, engine, vehicle) == "native"
        if native and not issubclass(cls, NativePhysics):
            return NativePhysics.from_vehicle(vehicle, road=road, speed=speed, timestep=timestep,
                                              action=action, engine="native")
        if native:
            from ..native import build_native_quarter_car

            qcm = build_native_quarter_car(vehicle or default_vehicle(), [road], float(speed), timestep,
                                           law="current")
        else:
            qcm = build_quarter_car(vehicle, road=road, timestep=timestep)
        physics = cls.from_model(wrapper.MjModel(qcm.model))
        physics._configure(qcm, float(speed), action)
        physics.start_episode(road)
        return physics

    def _configure(self, qcm: QuarterCarModel, speed: float, action: str) -> None:
        self._qcm = qcm
        self._setup_struts(QuarterCarCorners(qcm), speed, action)
        self._body_acc = np.zeros(1)  # zs'' of the last physics step, updated in place
        self._records: dict[str, np.ndarray] = {}
        self._buffer = np.empty((8, 1))  # per-sub-step records of the last step call, reused
        self._bind()

    def _bind(self) -> None:
        """Live (1, ...) views on mjData, the layout the rollout engine's steppers give."""
        raw = self.data.ptr
        self._raw = raw
        self._qpos = raw.qpos[None, :]
        self._qvel = raw.qvel[None, :]
        self._qacc = raw.qacc[None, :]
        self._ctrl = raw.ctrl[None, :]
        self._mocap_x = raw.mocap_pos[None, :, :][:, self._qcm.carrier_mocap, :1]
        q = self._qcm
        self._deflection = self._qpos[:, q.suspension_qpos]
        self._velocity = self._qvel[:, q.suspension_dof]

    def copy(self, share_model: bool = False) -> Physics:
        """A copy with its own mjData, strut state, road and episode position."""
        new = super().copy(share_model=share_model)
        new._configure(self._qcm, self._speed, self._drive.output)
        self._copy_struts_to(new)
        new._body_acc[:] = self._body_acc
        new._buffer = self._buffer.copy()
        names = ("suspension_deflection", "suspension_velocity", "body_position", "road_height",
                 "force", "yield_force", "body_acceleration", "generator_current")
        if self._records:
            n = self._records["force"].size
            new._records = dict(zip(names, new._buffer[:, :n]))
        return new

    # -- episode -------------------------------------------------------------------------------
    def start_episode(self, road: RoadProfile) -> None:
        """Static equilibrium over ``road`` at x = 0, no current, heightfield refilled.

        The same start as `regen_mj.rollout`: keyframe ``static_equilibrium``, heave = road height
        at x = 0, no velocity, no MR current or yield force. Nothing is uploaded to a renderer
        unless one already exists.
        """
        refill_road(self.model.ptr, road)
        if self._contexts is not None:  # a renderer holds the old heightfield
            hfield = mujoco.mj_name2id(self.model.ptr, mujoco.mjtObj.mjOBJ_HFIELD, "road")
            with self._contexts.gl.make_current() as ctx:
                ctx.call(mujoco.mjr_uploadHField, self.model.ptr, self._contexts.mujoco.ptr, hfield)
        self._episode_road(road)  # the engine's road lookup over every step, then its start state
        self._start_state()
        self._body_acc[:] = 0.0
        self._records = {}

    def _tracks(self, road: RoadProfile) -> tuple[RoadProfile]:
        return (road,)

    # -- stepping ------------------------------------------------------------------------------
    def step(self, nstep: int = 1) -> None:
        """Advance ``nstep`` physics steps with the held command, the force recomputed before each."""
        nstep = int(nstep)
        k0 = self._first_step(nstep)
        q = self._qcm
        ie, it, dh, dsus = q.elemrd_actuator, q.tire_actuator, q.heave_dof, q.suspension_dof
        model, raw, drive, command = self.model.ptr, self._raw, self._drive, self._command
        ctrl, qacc, mocap_x = self._ctrl, self._qacc, self._mocap_x
        deflection, velocity = self._deflection, self._velocity
        zs = self._qpos[:, q.heave_qpos]
        travel, heights = self._travel, self._road_heights
        if self._buffer.shape[1] < nstep:
            self._buffer = np.empty((8, nstep))
        rec_x, rec_v, rec_zs, rec_zr, rec_f, rec_y, rec_a, rec_g = self._buffer[:, :nstep]
        rec_e, chain = self._energy_buffer_for(nstep), drive.chain  # the self-powered loop's signals
        with self.check_invalid_state():
            for i in range(nstep):
                zr = heights[k0 + i]
                force = drive.step(command, deflection, velocity)
                ctrl[:, ie] = force
                ctrl[:, it] = zr
                mocap_x[:, 0] = travel[k0 + i]
                rec_x[i], rec_v[i], rec_zs[i], rec_zr[i] = deflection[0], velocity[0], zs[0], zr[0]
                rec_f[i], rec_y[i], rec_g[i] = force[0], drive.yield_force[0], drive.generator_current[0]
                if chain is not None:
                    rec_e[i] = chain.signals
                mujoco.mj_step(model, raw)
                self._body_acc[:] = qacc[:, dh]
                self._sus_acc[:] = qacc[:, dsus]
                rec_a[i] = self._body_acc[0]
        self._force[:] = force
        self._step_index = k0 + nstep
        self._records = {"suspension_deflection": rec_x, "suspension_velocity": rec_v,
                         "body_position": rec_zs, "road_height": rec_zr, "force": rec_f,
                         "yield_force": rec_y, "body_acceleration": rec_a,
                         "generator_current": rec_g}  # views of _buffer

    def last_interval(self) -> dict[str, np.ndarray]:
        """Signals of each physics sub-step of the last ``step`` call, (n,) arrays [SI].

        The state before each sub-step with the force applied over it, and the acceleration it
        gave, sampled as `regen_mj.rollout`'s log is: body_acceleration [m/s^2],
        dynamic_tire_load Kt (zt - zr) [N], power_load i^2 Ra [W], force [N],
        suspension_deflection [m], suspension_velocity [m/s]; with the self-powered loop also its
        signals (`regen_mj.energy.SIGNALS`: store_voltage, coil_demand_met, ...), and power_load is
        the loop's Ra q2 / dt, as in the engine's log. Empty arrays before the first step.
        """
        r = self._records
        if not r:
            empty = np.zeros(0)
            return {**{k: empty for k in ("body_acceleration", "dynamic_tire_load", "power_load",
                                          "force", "suspension_deflection", "suspension_velocity")},
                    **self._energy_interval(empty)}
        kt = self._qcm.vehicle.car.tire_stiffness
        x, v = r["suspension_deflection"].copy(), r["suspension_velocity"].copy()
        if self._elemrd is None:
            power = np.zeros_like(v)
        else:
            state = r["generator_current"] if self._drive.inductive else None
            power = self._elemrd.damping_parts(x, v, r["yield_force"], state)[2]
        return {
            "body_acceleration": r["body_acceleration"].copy(),
            "dynamic_tire_load": kt * (r["body_position"] - x - r["road_height"]),
            "power_load": power,
            "force": r["force"].copy(),
            "suspension_deflection": x,
            "suspension_velocity": v,
            **self._energy_interval(power),  # self-powered: the loop's signals, its power_load
        }

    def reward_signals(self) -> np.ndarray:
        """(3, n) C-contiguous: body_acceleration [m/s^2], dynamic_tire_load [N] and power_load
        [W] of each physics sub-step of the last ``step`` call, as in `last_interval` (what the
        reward reads); (3, 0) before the first step."""
        signals = self.last_interval()
        return np.array([signals["body_acceleration"], signals["dynamic_tire_load"], signals["power_load"]])

    # -- what the controllers of regen_mj.control see -------------------------------------------
    def controller_observation(self) -> Observation:
        """The `regen_mj.control.Observation` the rollout engine would give at this step (live views)."""
        q = self._qcm
        k = self._step_index
        return Observation(
            body_position=self._qpos[:, q.heave_qpos],
            suspension_deflection=self._deflection,
            suspension_velocity=self._velocity,
            body_velocity=self._qvel[:, q.heave_dof],
            body_acceleration=self._body_acc,
            road_height=self._road_heights[k],
            time=k * self._dt,
            wheel_acceleration=self._body_acc - self._sus_acc,  # zt'', as the rollout computes it
            road_ahead=RoadAhead([self._road], np.zeros(1, dtype=np.int64), self._speed),
        )

    # -- named accessors -----------------------------------------------------------------------
    @property
    def vehicle(self) -> VehicleParams:
        return self._qcm.vehicle

    def body_position(self) -> np.ndarray:
        """zs from static equilibrium [m], (1,)."""
        return self._qpos[:, self._qcm.heave_qpos].copy()

    def wheel_position(self) -> np.ndarray:
        """zt from static equilibrium [m], (1,)."""
        q = self._qcm
        return self._qpos[:, q.heave_qpos] - self._qpos[:, q.suspension_qpos]

    def suspension_deflection(self) -> np.ndarray:
        """SWS zs - zt from static equilibrium [m], (1,)."""
        return self._deflection.copy()

    def suspension_velocity(self) -> np.ndarray:
        """v = zs' - zt' [m/s], (1,)."""
        return self._velocity.copy()

    def body_velocity(self) -> np.ndarray:
        """zs' [m/s], (1,)."""
        return self._qvel[:, self._qcm.heave_dof].copy()

    def wheel_velocity(self) -> np.ndarray:
        """zt' [m/s], (1,)."""
        return self._qvel[:, self._qcm.heave_dof] - self._velocity

    def body_acceleration(self) -> np.ndarray:
        """SMA zs'' over the last physics step [m/s^2], (1,); zero at the start of an episode."""
        return self._body_acc.copy()

    def wheel_acceleration(self) -> np.ndarray:
        """zt'' over the last physics step [m/s^2], (1,)."""
        return self._body_acc - self._sus_acc

    def road_height(self) -> np.ndarray:
        """zr under the contact patch now [m], (1,)."""
        return self._road_heights[self._step_index].copy()

    def tire_deflection(self) -> np.ndarray:
        """zt - zr from static equilibrium [m], (1,); positive when the tire unloads."""
        return self.wheel_position() - self._road_heights[self._step_index]

    def dynamic_tire_load(self) -> np.ndarray:
        """DTL Kt (zt - zr) [N], (1,)."""
        return self.vehicle.car.tire_stiffness * self.tire_deflection()

    def power_load(self) -> np.ndarray:
        """Power into the generator's load i^2 Ra at the current state [W], (1,); 0 for "force";
        with the self-powered loop, the converter's input Ra q2 / dt over the last physics step."""
        if self._elemrd is None:
            return np.zeros(1)
        if self.self_powered:
            from ..energy import SIGNALS

            return self._drive.chain.signals[SIGNALS.index("power_load")].copy()
        state = self._drive.generator_current if self._drive.inductive else None
        return self._elemrd.damping_parts(self._deflection, self._velocity, self._drive.yield_force, state)[2]


def check_action(action: Any) -> str:
    """``action``, one of `regen_mj.strut.OUTPUTS` ("current", "force"), else ParameterError."""
    if not (isinstance(action, str) and action in OUTPUTS):
        raise ParameterError(f"action = {action!r}: accepted are 'current', 'force'")
    return action


def task_engine(action: str, engine: str | None = None, vehicle: VehicleParams | None = None) -> str:
    """The engine of a quarter-car task: ``engine``, or (None) "native" for the coil-current
    action and "python" for the force action (the plugin has no law that takes a force)."""
    check_action(action)
    if engine is None:
        return "native" if action == "current" else "python"
    if not (isinstance(engine, str) and engine in ENGINES):
        raise ParameterError(f"engine = {engine!r}: accepted are 'native', 'python'")
    if engine == "native" and action != "current":
        raise ParameterError(f"action = {action!r} with engine 'native': the ELEMRD plugin's law takes a coil "
                             "current; accepted is action 'current', or engine 'python' for a force")
    return engine


class NativePhysics(NativeCornerPhysics, Physics):
    """The quarter car on the native engine: a task step is ctrl plus one `mujoco.rollout` call.

    The held coil current is the ``elemrd`` plugin's ctrl (its law ``current``: clipped to
    [0, I_max], then the coil, MR and winding dynamics and the force law in C); the tire plugin
    reads the episode's road from the model's ``road_profile`` numeric (refilled in place each
    episode). ``step(n)`` runs the n sub-steps in MuJoCo's own loop on this physics' mjData
    (`regen_mj.tasks.native_steps`, shared with the full car), recording each sub-step's state
    and sensors, from which `last_interval` and the reward read their signals (the plugin's step
    signals: DTL, load power, body acceleration). Between agent steps nothing else runs; the
    carrier mocap (drawing only) is moved once per agent step. The accessors are those of `Physics`.
    """

    def _configure(self, qcm: QuarterCarModel, speed: float, action: str) -> None:
        super()._configure(qcm, speed, action)
        self._setup_native()
        n = self._native
        self._elemrd_plugin_state = int(n.elemrd_state[0])  # the ELEMRD's plugin_state address (kept name)
        self._reward_columns = np.concatenate((n.accel_columns, n.dtl_columns, n.pload_columns))

    def _after_native_step(self, k: int) -> None:
        self._body_acc[0] = self._raw.qacc[self._qcm.heave_dof]  # the last sub-step's

    def last_interval(self) -> dict[str, np.ndarray]:
        """As `Physics.last_interval`; read from the recorded sub-steps (the plugin's step signals:
        Kt (zs - x - zr), i^2 Ra and zs'' of each sub-step, the force sensor)."""
        n = self._native
        if not n.recorded:
            return super().last_interval()
        power = n.columns(n.pload_columns)[:, 0]  # self-powered: the loop's Ra q2 / dt
        return {
            "body_acceleration": n.columns(n.accel_columns)[:, 0],
            "dynamic_tire_load": n.columns(n.dtl_columns)[:, 0],
            "power_load": power,
            "force": n.force()[:, 0],
            "suspension_deflection": n.before(n.qpos_columns)[:, 0],
            "suspension_velocity": n.before(n.qvel_columns)[:, 0],
            **self._energy_interval(power),
        }

    def reward_signals(self) -> np.ndarray:
        """As `Physics.reward_signals`, gathered from the recorded plugin step signals at once."""
        if not self._native.recorded:
            return np.zeros((3, 0))
        return np.ascontiguousarray(self._native.columns(self._reward_columns).T)

    def power_load(self) -> np.ndarray:
        """Power into the generator's load i^2 Ra at the current state [W], (1,) (self-powered: the
        loop's Ra q2 / dt over the last physics step, from the plugin's state)."""
        from ..native import STATE_GENERATOR, STATE_YIELD

        if self.self_powered:
            return self._raw.plugin_state[self._native.pload_columns - self._native.layout.elemrd
                                          + self._native.elemrd_state]

        state = self._native.plugin_state(self._raw, STATE_GENERATOR) if self._drive.inductive else None
        return self._elemrd.damping_parts(self._deflection, self._velocity,
                                          self._native.plugin_state(self._raw, STATE_YIELD), state)[2]


class SuspensionTask(control.Task):
    """Common part of the quarter-car tasks: command, observations, reward.

    Reward per control step, in [0, 1], the weighted sum of three terms each averaged over the
    physics sub-steps of the step (`Physics.last_interval`):

    * comfort = exp(-(a / a_s)^2 / 2), a the sprung-mass acceleration [m/s^2];
    * road_holding = exp(-(DTL / F_s)^2 / 2), DTL = Kt (zt - zr) [N];
    * energy = min(P / P_s, 1), P = i^2 Ra the power into the generator's load [W]
      (0 with ``action="force"``: no ELEMRD).

    The scales a_s, F_s, P_s are set by each task; the weights default to 0.45, 0.45, 0.1.

    Parameters
    ----------
    random : int, numpy RandomState or None
        Decides every episode's road (through a road seed drawn per episode); an integer seed is
        0 .. 2**32 - 1 (numpy's RandomState).
    privileged : bool
        Also observe ``privileged/tire_deflection``, ``privileged/road_height`` and
        ``privileged/body_position``, which a car cannot measure (full-state controllers).
    road_seed : int or None
        Fix the road: every episode drives on the road of this seed (evaluation on one road),
        0 .. 2**63 - 1 (``regen-mj run --seed``'s range).
    reward_weights : dict or None
        Weights of "comfort", "road_holding", "energy" (>= 0, summing to 1).

    A bad argument is a `ParameterError` naming it (bools are not numbers, nor "yes" a bool).
    ``visualize_reward`` (dm_control's `suite.load` sets it) is kept and changes nothing: the
    models have no reward-coloured materials.
    """

    # What a domain's task observes and rewards; the full car's task overrides these.
    measured_keys: tuple[str, ...] = MEASURED
    privileged_keys: tuple[str, ...] = PRIVILEGED
    reward_term_names: tuple[str, ...] = REWARD_TERMS
    default_reward_weights: dict[str, float] = DEFAULT_REWARD_WEIGHTS
    scale_names: tuple[str, ...] = SCALES
    roads: int = ROADS  # road-sized arrays of an episode (`arguments.check_episode`)
    visualize_reward: bool = False  # dm_control suite.load's flag: kept, no effect (see above)

    def __init__(self, *, random: Any = None, privileged: bool = False, road_seed: int | None = None,
                 reward_weights: dict[str, float] | None = None,
                 scales: dict[str, float]):
        self._random = arguments.random_state(random)
        self.privileged = arguments.boolean(privileged, "privileged")
        self._fixed_road_seed = arguments.road_seed(road_seed)
        self.road_seed: int | None = None  # the seed of the current episode's road
        self.reward_weights = check_reward_weights(reward_weights, self.reward_term_names,
                                                   self.default_reward_weights)
        self.scales = arguments.given_scales(scales, self.scale_names)  # each finite > 0

    @property
    def random(self) -> np.random.RandomState:
        """The task's random state (dm_control convention)."""
        return self._random

    def make_road(self, seed: int) -> RoadProfile:  # pragma: no cover - abstract
        """The road of one episode, drawn from ``numpy.random.default_rng(seed)``."""
        raise NotImplementedError

    # -- dm_control Task -----------------------------------------------------------------------
    def initialize_episode(self, physics: Physics) -> None:
        if self._fixed_road_seed is not None:
            self.road_seed = self._fixed_road_seed
        else:
            self.road_seed = int(self._random.randint(0, ROAD_SEED_HIGH))
        physics.start_episode(self.make_road(self.road_seed))

    def before_step(self, action: Any, physics: Physics) -> None:
        physics.set_command(action)

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        return physics.action_spec()

    # No observation_spec: control.Environment infers it from get_observation, which keeps
    # environment_kwargs={"flat_observation": True} working (an explicit spec would override it).

    def observation_keys(self, physics: Physics | None = None) -> tuple[str, ...]:
        """Keys of the observation dict, in order: measured, the store's (`SELF_POWERED`, when
        ``physics`` runs the self-powered loop), then privileged ones if enabled."""
        privileged = tuple(PRIVILEGED_PREFIX + k for k in self.privileged_keys) if self.privileged else ()
        loop = SELF_POWERED if physics is not None and physics.self_powered else ()
        return self.measured_keys + loop + privileged

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        for key in self.measured_keys:
            obs[key] = getattr(physics, key)()
        if physics.self_powered:  # the store a self-powered car measures (its own electronics)
            for key in SELF_POWERED:
                obs[key] = getattr(physics, key)()
        if self.privileged:
            for key in self.privileged_keys:
                obs[PRIVILEGED_PREFIX + key] = getattr(physics, key)()
        return obs

    def reward_terms(self, physics: Physics) -> collections.OrderedDict:
        """Each reward term in [0, 1] over the last control step (zeros before the first step)."""
        signals = physics.reward_signals()
        n = signals.shape[1]
        if n == 0:
            return collections.OrderedDict((k, 0.0) for k in REWARD_TERMS)
        scales = self.scales
        scaled = signals / np.array([[scales["comfort_scale"]], [scales["holding_scale"]], [scales["power_scale"]]])
        gauss = scaled[:2]
        # Rows of C-contiguous arrays, ndarray.sum / n rather than np.mean, np.minimum/maximum
        # rather than np.clip: each term's value as the formula on its own (n,) signal (numpy's
        # pairwise sum along a contiguous row), at a fraction of the Python overhead.
        bells = np.exp(-0.5 * gauss * gauss).sum(axis=1)
        return collections.OrderedDict((
            ("comfort", float(bells[0]) / n),
            ("road_holding", float(bells[1]) / n),
            ("energy", float(np.minimum(np.maximum(scaled[2], 0.0), 1.0).sum()) / n),
        ))

    def get_reward(self, physics: Physics) -> float:
        terms = self.reward_terms(physics)
        return float(sum(self.reward_weights[k] * terms[k] for k in self.reward_term_names))

    def get_termination(self, physics: Physics) -> None:
        return None  # episodes end at the time limit


def check_reward_weights(weights: dict[str, float] | None, terms: tuple[str, ...],
                         defaults: dict[str, float]) -> dict[str, float]:
    """Reward weights: one >= 0 for each of ``terms``, summing to 1; ``defaults`` if None."""
    if weights is None:
        return dict(defaults)
    if not isinstance(weights, Mapping) or set(weights) != set(terms):
        raise ParameterError(
            f"reward_weights = {weights!r}: accepted is a dict with keys {', '.join(terms)}")
    out = {}
    for key in terms:
        value = weights[key]
        if not (arguments.is_real(value) and math.isfinite(value) and value >= 0):
            raise ParameterError(f"reward_weights[{key!r}] = {value!r}: accepted range is >= 0")
        out[key] = float(value)
    if not math.isclose(sum(out.values()), 1.0, rel_tol=0, abs_tol=1e-9):
        raise ParameterError(
            f"reward_weights sum to {sum(out.values())!r}: accepted is a sum of 1 (reward in [0, 1])")
    return out


class Ride(SuspensionTask):
    """Ride on an ISO 8608 random road, redrawn every episode (`regen_mj.rollout.make_road`).

    The episode's road is exactly the road of ``regen-mj run --seed S`` for the same speed,
    duration (the time limit), timestep and road options, with S = ``task.road_seed``.
    Reward scales (defaults): a_s and F_s are the exact stationary RMS of SMA and DTL of the
    passive reference car (``car.passive_damping``) on this road class and speed
    (`regen_mj.analysis.stationary_rms`), so the passive car scores about
    1 / sqrt(2) per term; P_s is the mean power the road puts into the car,
    pi^2 Kt Gd(n0) n0^2 u (`regen_mj.analysis.road_input_power`), the most a damper could
    harvest on average.
    """

    def __init__(self, config: RunConfig, vehicle: VehicleParams, **kwargs: Any):
        arguments.check_episode(config, self.roads, "quarter_car/ride")
        self.config = config
        car = vehicle.car
        given = arguments.given_scales(kwargs.pop("scales", None), self.scale_names)

        def defaults() -> dict[str, float]:
            out = {}
            if "comfort_scale" not in given or "holding_scale" not in given:
                reference = stationary_rms(car, car.passive_damping, config.road, config.speed)
                out.update(comfort_scale=reference.sma_rms, holding_scale=reference.dtl_rms)
            if "power_scale" not in given:
                out["power_scale"] = road_input_power(car, config.road, config.speed)
            return out

        super().__init__(scales=arguments.derived_scales(given, defaults, config.speed), **kwargs)

    def make_road(self, seed: int) -> RoadProfile:
        return make_road(self.config, seed)


class Bump(SuspensionTask):
    """One cosine bump on a flat road, at a distance drawn every episode.

    Road: ``z(x) = h (1 - cos(2 pi (x - x0) / L)) / 2`` for x0 <= x <= x0 + L, else 0, sampled on
    the grid u dt like the ride road; x0 is drawn uniformly from ``start_range`` each episode so a
    policy must react to what it measures rather than learn when the bump comes.
    Reward scales (defaults): a_s = 2 m/s^2, F_s = 1000 N, P_s = 100 W (the order of the passive
    car's RMS values over the default bump episode; docs/tasks.md).
    """

    def __init__(self, config: RunConfig, *, height: float, length: float,
                 start_range: tuple[float, float], **kwargs: Any):
        arguments.check_episode(config, self.roads, "quarter_car/bump")
        self.config = config
        height = arguments.positive(height, "height", "m")  # the bump's
        length = arguments.positive(length, "length", "m")
        lo, hi = arguments.pair(start_range, "start_range", "m")
        road_end = config.speed * config.duration
        if not (0 <= lo <= hi and hi + length <= road_end):
            raise ParameterError(
                f"bump start_range = {start_range!r} m: accepted is 0 <= low <= high with the bump "
                f"ending on the episode's road (high + length <= u T = {road_end:g} m)"
            )
        self.height, self.length, self.start_range = height, length, (lo, hi)
        scales = {"comfort_scale": 2.0, "holding_scale": 1000.0, "power_scale": 100.0,
                  **arguments.given_scales(kwargs.pop("scales", None), self.scale_names)}
        super().__init__(scales=scales, **kwargs)
        self.bump_start: float | None = None  # x0 of the current episode [m]

    def make_road(self, seed: int) -> RoadProfile:
        rng = np.random.default_rng(seed)
        lo, hi = self.start_range
        self.bump_start = float(rng.uniform(lo, hi)) if hi > lo else lo
        return bump_profile(self.config, self.height, self.length, self.bump_start)


def bump_profile(config: RunConfig, height: float, length: float, start: float) -> RoadProfile:
    """The cosine bump road over [0, u T + margin] on the spacing of ``config`` [m]."""
    # The grid `make_road` gives the ride road (generate_profile's sample count rule).
    dx = config.profile_spacing
    nx = max(math.ceil((config.speed * config.duration + ROAD_MARGIN) / dx - 1e-9), 1) + 1
    x = np.arange(nx) * dx
    phase = np.clip((x - start) / length, 0.0, 1.0)
    heights = 0.5 * height * (1.0 - np.cos(2.0 * np.pi * phase))
    return RoadProfile(spacing=dx, heights=heights, start=0.0)


def _episode_config(time_limit: float, speed: float, timestep: float, road: RoadSpec | None,
                    road_spacing: float | None) -> RunConfig:
    """The episode's `RunConfig`, each argument checked under its task keyword's name (the work and
    memory bounds are the task classes', `arguments.check_episode`)."""
    if not (arguments.is_real(time_limit) and math.isfinite(time_limit) and time_limit > 0):
        raise ParameterError(
            f"time_limit = {time_limit!r} s: accepted range is a finite number > 0 (the road is "
            f"generated for the whole episode){arguments.not_a_number(time_limit)}")
    arguments.positive(speed, "speed", "m/s")
    arguments.positive(timestep, "timestep", "s")
    if time_limit < timestep:
        raise ParameterError(f"time_limit = {time_limit!r} s: accepted range is at least one physics step "
                             f"(timestep {timestep!r} s)")
    if road is not None and not isinstance(road, RoadSpec):
        raise ParameterError(f"road = {road!r}: accepted is None or a regen_mj.road.RoadSpec")
    if road_spacing is not None:
        arguments.positive(road_spacing, "road_spacing", "m")
    try:
        return RunConfig(speed=float(speed), duration=float(time_limit), dt=float(timestep), warmup=0.0,
                         road=road if road is not None else RoadSpec(), road_spacing=road_spacing)
    except ParameterError as exc:  # RunConfig's own bounds (steps, subnormals), under the task's names
        text = str(exc)
        for field, keyword in (("duration = ", "time_limit = "), ("dt = ", "timestep = ")):
            text = text.replace(field, keyword)
        raise ParameterError(text) from None


def _environment_kwargs(environment_kwargs: Any, time_limit: float, timestep: float) -> dict[str, Any]:
    """``environment_kwargs`` checked (`arguments.environment_kwargs`), the default agent step added."""
    return arguments.environment_kwargs(environment_kwargs, float(time_limit), float(timestep),
                                        DEFAULT_CONTROL_TIMESTEP)


def _environment(physics: Physics, task: SuspensionTask, time_limit: float,
                 environment_kwargs: dict[str, Any]) -> control.Environment:
    """The environment; ``environment_kwargs`` as `_environment_kwargs` returned them."""
    return control.Environment(physics, task, time_limit=float(time_limit), **environment_kwargs)


def _vehicle(vehicle: Any) -> VehicleParams:
    if vehicle is None:
        return default_vehicle()
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError(f"vehicle = {vehicle!r}: accepted is None or a regen_mj.params.VehicleParams")
    return vehicle


def _checked_build(config: RunConfig, vehicle: VehicleParams, action: Any, engine: Any,
                   environment_kwargs: Any) -> dict[str, Any]:
    """What the factories check before any road is drawn or model compiled: the action and engine,
    the timestep against the car's modes (`regen_mj.model.check_timestep`, as ``regen-mj run``),
    the environment's keywords. Returns the checked ``environment_kwargs``."""
    from ..model import check_timestep

    task_engine(action, engine)
    check_timestep(config.dt, vehicle)
    return _environment_kwargs(environment_kwargs, config.duration, config.dt)


@SUITE.add("benchmarking")
def ride(time_limit: float = RIDE_TIME_LIMIT, random: Any = None, *, road_class: str = "C",
         speed: float = 20.0, road: RoadSpec | None = None, road_spacing: float | None = None,
         timestep: float = DEFAULT_TIMESTEP, vehicle: VehicleParams | None = None,
         action: str = "current", privileged: bool = False, road_seed: int | None = None,
         reward_weights: dict[str, float] | None = None, scales: dict[str, float] | None = None,
         environment_kwargs: dict[str, Any] | None = None, engine: str | None = None) -> control.Environment:
    """The ride task: an ISO 8608 road of ``road_class`` (or the full ``road`` spec) at ``speed``.

    ``road`` overrides ``road_class``; ``scales`` may set ``comfort_scale`` [m/s^2],
    ``holding_scale`` [N], ``power_scale`` [W]. ``engine``: "native" (default for the current
    action: `NativePhysics`) or "python" (`Physics`); see `task_engine`. See `Ride` and
    `SuspensionTask`.
    """
    vehicle = _vehicle(vehicle)
    if road is not None and not isinstance(road, RoadSpec):
        raise ParameterError(f"road = {road!r}: accepted is None or a regen_mj.road.RoadSpec")
    spec = road if road is not None else RoadSpec(road_class=road_class)
    config = _episode_config(time_limit, speed, timestep, spec, road_spacing)
    environment_kwargs = _checked_build(config, vehicle, action, engine, environment_kwargs)
    task = Ride(config, vehicle, random=random, privileged=privileged, road_seed=road_seed,
                reward_weights=reward_weights, scales=scales)
    physics = Physics.from_vehicle(vehicle, road=make_road(config, 0), speed=speed,
                                   timestep=timestep, action=action, engine=engine)
    return _environment(physics, task, time_limit, environment_kwargs)


@SUITE.add("benchmarking")
def bump(time_limit: float = BUMP_TIME_LIMIT, random: Any = None, *, height: float = 0.05,
         length: float = 2.5, start_range: tuple[float, float] = (5.0, 10.0), speed: float = 10.0,
         road_spacing: float | None = None, timestep: float = DEFAULT_TIMESTEP,
         vehicle: VehicleParams | None = None, action: str = "current", privileged: bool = False,
         road_seed: int | None = None, reward_weights: dict[str, float] | None = None,
         scales: dict[str, float] | None = None,
         environment_kwargs: dict[str, Any] | None = None, engine: str | None = None) -> control.Environment:
    """The bump task: a cosine bump ``height`` [m] high and ``length`` [m] long at ``speed`` [m/s].

    The bump starts at x0 drawn uniformly from ``start_range`` [m] each episode; ``engine`` as in
    `ride`. See `Bump`.
    """
    vehicle = _vehicle(vehicle)
    config = _episode_config(time_limit, speed, timestep, None, road_spacing)
    environment_kwargs = _checked_build(config, vehicle, action, engine, environment_kwargs)
    radius = vehicle.car.wheel_radius
    if arguments.is_real(height) and not height <= radius:
        # The tire is a point contact: an obstacle taller than the wheel is outside what it models
        # (a 2 m bump threw the body 39 m up, a 1e9 m one 13.6 km).
        raise ParameterError(f"height = {height!r} m: accepted range is above 0 to the wheel radius, "
                             f"{radius:g} m (QuarterCarParams.wheel_radius; the tire is a point contact)")
    task = Bump(config, height=height, length=length, start_range=start_range, random=random,
                privileged=privileged, road_seed=road_seed, reward_weights=reward_weights,
                scales=scales)
    physics = Physics.from_vehicle(vehicle, road=bump_profile(config, task.height, task.length, task.start_range[0]),
                                   speed=speed, timestep=timestep, action=action, engine=engine)
    return _environment(physics, task, time_limit, environment_kwargs)
