"""Record a dm-control task episode of any policy, and replay it in meshcat.

```python
from regen_mj import tasks
from regen_mj.episode import record_episode

env = tasks.load("quarter_car", "ride", task_kwargs={"random": 0, "time_limit": 5.0})
recording = record_episode(env, lambda time_step: [0.5])     # any callable time_step -> action
print(recording.summary()["return"], recording.summary()["metrics"]["sma_rms"])
recording.write_html("episode.html")                         # a self-contained meshcat replay
```

`record_episode` runs one episode through `regen_mj.tasks.run_episode` (the tasks' own loop) with
the policy wrapped so that, before each action, the physics state is kept: qpos and the mocap
positions of every agent step, FIRST included (n + 1 states for n steps), and each step's
physics sub-step signals (`Physics.last_interval`). `EpisodeRecording.replay` turns the states
into the same meshcat `regen_mj.viz.Replay` as ``regen-mj run --html`` (one frame per agent
step by default), so the full car draws as the full car. ``regen-mj episode`` is the command
line (`regen_mj.cli.episode`); docs/tasks.md.

The carrier (the mocap body the car hangs from, which only matters for drawing) of a recorded
state k is put at the task's own travel x(k) = u k dt plus the carrier's offset read from the
model (`carrier_offsets`: 0 for the quarter car, the CG's distance ahead of the rear axle for the
full car), as the rollout engines' blocks have it, rather than where the task left it: the numpy
protocol moves it before each MuJoCo step, so after a step it holds the previous sub-step's x.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .params import ParameterError

# last_interval signal -> summary metric names (as `regen-mj run` names them)
CORNER_SUFFIXES = ("fl", "fr", "rl", "rr")  # regen_mj.full_car.CORNERS (not imported: light module)


@dataclass
class EpisodeRecording:
    """One recorded episode of n agent steps.

    log: the tasks' `EpisodeLog` (observations (n + 1, ...), actions (n, ...), rewards (n,),
    reward terms (n,)); time (n + 1,) [s]; qpos (n + 1, nq); mocap_pos (n + 1, nmocap, 3): the
    physics state at each agent step, FIRST included; signals: each `last_interval` signal over
    every physics sub-step, (n nsub, ...); model: a copy of the compiled model as it ran (this
    episode's heightfield); control_timestep and physics_timestep [s]; info: what the task drew
    for this episode (road_seed, bump_start, event_time where the task has them).
    """

    log: Any
    time: np.ndarray
    qpos: np.ndarray
    mocap_pos: np.ndarray
    signals: dict[str, np.ndarray]
    model: Any
    control_timestep: float
    physics_timestep: float
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def steps(self) -> int:
        """Agent steps n."""
        return len(self.log.reward)

    def replay(self, *, fps: float | None = None, camera: str = "chase"):
        """The meshcat `regen_mj.viz.Replay` of the recorded states (``fps`` None: one frame per
        agent step, at most `regen_mj.viz.viewer.MAX_FPS` a second)."""
        from .viz.viewer import Replay

        return Replay.from_states(self.model, self.qpos, self.mocap_pos, self.time,
                                  dt=self.control_timestep, fps=fps, camera=camera)

    def write_html(self, path: str | os.PathLike, *, fps: float | None = None, overwrite: bool = True,
                   title: str = "regen-mj episode") -> None:
        """Write the self-contained meshcat replay (`regen_mj.viz.write_html`: an exclusive
        temporary renamed into place; ``overwrite`` False refuses an existing file)."""
        from .viz.viewer import write_html

        write_html(path, self.replay(fps=fps).commands(), overwrite=overwrite, title=title)

    def summary(self) -> dict[str, Any]:
        """Return, steps, duration [s], mean reward and reward terms, the task's draws (`info`),
        and ride metrics over every physics sub-step of the episode (no warm-up), named and
        defined as ``regen-mj run`` names them (`episode_metrics`)."""
        log = self.log
        return {
            "steps": self.steps,
            "duration": self.steps * self.control_timestep,
            "control_timestep": self.control_timestep,
            "physics_timestep": self.physics_timestep,
            "return": log.episode_return,
            "reward_mean": float(np.mean(log.reward)) if self.steps else 0.0,
            "reward_terms": {k: float(np.mean(v)) for k, v in log.reward_terms.items()},
            **self.info,
            "metrics": {**episode_metrics(self.signals, self.physics_timestep), **log.info},  # + energy accounts
        }


def episode_metrics(signals: dict[str, np.ndarray], dt: float) -> dict[str, float]:
    """Ride metrics of sub-step signals (`Physics.last_interval`, concatenated): RMS and peaks
    over all samples, ISO 2631-1 Wk comfort of the sprung-mass acceleration (`regen_mj.comfort`).

    One strut ((n,) signals): sma_rms, sma_wk_rms, vdv, crest_factor [m/s^2, m/s^1.75, -],
    dtl_rms [N], sws_rms, sws_peak [m], power_load_mean [W]. Four struts ((n, 4), fl fr rl rr):
    heave/pitch/roll_acc_rms, heave_acc_wk_rms, heave_vdv, heave_crest_factor from
    ``body_accelerations`` (n, 3), dtl_rms_<c>, sws_rms_<c>, sws_peak_<c>, power_load_mean_<c>
    and power_load_mean (the four summed).
    """
    from .comfort import ComfortAccumulator

    out: dict[str, float] = {}
    if "suspension_deflection" not in signals or len(signals["suspension_deflection"]) == 0:
        return out  # not a regen_mj task's physics, or no step

    def comfort(acc: np.ndarray) -> dict[str, float]:
        meter = ComfortAccumulator(1, dt)
        meter.add(np.asarray(acc, dtype=np.float64).reshape(-1, 1))
        return {k: float(v[0]) for k, v in meter.result().items()}

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(np.square(x))))

    deflection = np.asarray(signals["suspension_deflection"])
    if deflection.ndim == 1:
        suffixes = [""]
    elif deflection.shape[1] == len(CORNER_SUFFIXES):
        suffixes = [f"_{c}" for c in CORNER_SUFFIXES]
    else:
        suffixes = [f"_{i}" for i in range(deflection.shape[1])]
    if "body_accelerations" in signals:  # the full car: heave, pitch, roll
        body = np.asarray(signals["body_accelerations"])
        for j, name in enumerate(("heave", "pitch", "roll")):
            out[f"{name}_acc_rms"] = rms(body[:, j])
        wk = comfort(body[:, 0])
        out.update(heave_acc_wk_rms=wk["sma_wk_rms"], heave_vdv=wk["vdv"], heave_crest_factor=wk["crest_factor"])
    acc = np.asarray(signals.get("body_acceleration", np.zeros((0, 0))))
    if acc.ndim == 1:  # the quarter car's sprung mass
        out["sma_rms"] = rms(acc)
        out.update(comfort(acc))
    columns = lambda x: [x] if x.ndim == 1 else [x[:, i] for i in range(x.shape[1])]  # noqa: E731
    for key, signal_name in (("dtl_rms", "dynamic_tire_load"), ("sws_rms", "suspension_deflection")):
        for suffix, column in zip(suffixes, columns(np.asarray(signals[signal_name]))):
            out[f"{key}{suffix}"] = rms(column)
    for suffix, column in zip(suffixes, columns(deflection)):
        out[f"sws_peak{suffix}"] = float(np.max(np.abs(column)))
    power = np.asarray(signals["power_load"])
    if power.ndim == 1:
        out["power_load_mean"] = float(np.mean(power))
    else:
        for suffix, column in zip(suffixes, columns(power)):
            out[f"power_load_mean{suffix}"] = float(np.mean(column))
        out["power_load_mean"] = float(np.mean(power.sum(axis=1)))
    return out


def _task_info(task) -> dict[str, Any]:
    info = {}
    for name in ("road_seed", "bump_start", "event_time"):
        value = getattr(task, name, None)
        if value is not None:
            info[name] = value
    return info


def record_episode(environment, policy: Callable[[Any], Any], *,
                   max_steps: int | None = None) -> EpisodeRecording:
    """Reset ``environment`` (a `regen_mj.tasks` environment, or any dm_control
    `control.Environment`) and run ``policy`` (``action = policy(time_step)``: a
    `regen_mj.tasks.ControllerPolicy`, a trained agent's ``step``, a lambda) until the episode
    ends or ``max_steps`` agent steps, keeping what `EpisodeRecording` holds.

    Physics without ``last_interval`` give no sub-step signals (no metrics); physics without
    ``travel`` (not a regen_mj task) keep their mocap positions as they are after each step;
    a task's carrier is put at its travel (`carrier_offsets`).
    """
    from .tasks import run_episode

    if max_steps is not None and not (isinstance(max_steps, (int, np.integer))
                                      and not isinstance(max_steps, bool) and max_steps >= 0):
        raise ParameterError(f"max_steps = {max_steps!r}: accepted is None or an integer >= 0")
    if not callable(policy):
        raise ParameterError(f"policy {policy!r}: accepted is a callable time_step -> action")
    physics = environment.physics
    states: dict[str, list] = {"qpos": [], "mocap": [], "time": [], "travel": []}
    parts: dict[str, list[np.ndarray]] = {}
    has_travel = callable(getattr(physics, "travel", None)) and hasattr(physics, "step_index")

    def keep_state() -> None:
        data = physics.data
        states["qpos"].append(np.array(data.qpos, dtype=np.float64))
        states["mocap"].append(np.array(data.mocap_pos, dtype=np.float64).reshape(-1, 3))
        if has_travel:
            k = int(physics.step_index)
            states["travel"].append(physics.travel())
            states["time"].append(k * float(physics.timestep()))
        else:
            states["time"].append(float(data.time))

    def keep_signals() -> None:
        interval = getattr(physics, "last_interval", None)
        if interval is None:
            return
        for key, value in interval().items():
            if len(value):
                parts.setdefault(key, []).append(np.array(value))

    def recording(time_step):
        if time_step.first():  # a fresh episode: drop whatever an earlier reset left
            for v in states.values():
                v.clear()
            parts.clear()
        else:
            keep_signals()
        keep_state()
        return policy(time_step)

    log = run_episode(environment, recording, max_steps=max_steps)
    if len(log.reward):
        keep_signals()
    keep_state()
    qpos = np.stack(states["qpos"])
    mocap = np.stack(states["mocap"])
    model = copy.copy(physics.model.ptr)  # this episode's road: the next reset refills the task's
    if has_travel:
        mocap = _carrier_at_travel(model, mocap, states["travel"])
    return EpisodeRecording(
        log=log,
        time=np.array(states["time"], dtype=np.float64),
        qpos=qpos,
        mocap_pos=mocap,
        signals={k: np.concatenate(v, axis=0) for k, v in parts.items()},
        model=model,
        control_timestep=float(environment.control_timestep()),
        physics_timestep=float(physics.timestep()),
        info=_task_info(environment.task),
    )


def carrier_offsets(model) -> dict[int, float]:
    """Mocap id -> offset b [m] of each carrier: x(carrier) = travel + b puts the rearmost tire
    of the car it carries at the task's travel (the x of the rear contact patches).

    Carriers are the mocap bodies above the sites the tire actuators act at (site transmission);
    b is the carrier's x minus the rearmost such site's x at the model's rest pose: 0 for the
    quarter car, the CG's distance ahead of the rear axle for the full car (the engines' offset).
    """
    import mujoco

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    rearmost: dict[int, float] = {}
    for actuator in range(model.nu):
        if model.actuator_trntype[actuator] != mujoco.mjtTrn.mjTRN_SITE:
            continue
        site = int(model.actuator_trnid[actuator, 0])
        body = int(model.site_bodyid[site])
        while body > 0 and model.body_mocapid[body] < 0:
            body = int(model.body_parentid[body])
        if body <= 0:
            continue
        x = float(data.site_xpos[site, 0] - data.xpos[body, 0])
        mocap = int(model.body_mocapid[body])
        rearmost[mocap] = min(rearmost.get(mocap, math.inf), x)
    return {mocap: -x for mocap, x in rearmost.items()}


def _carrier_at_travel(model, mocap: np.ndarray, travel: list[float]) -> np.ndarray:
    """``mocap`` (n, nmocap, 3) with each carrier's x at the task's travel (n,) plus its offset.

    What the task left in mjData is not used for x: the numpy-protocol physics sets the carrier
    before each MuJoCo step (so after a step it holds the previous sub-step's x, and x = 0 right
    after reset), a native physics may set it once per agent step or not at all.
    """
    out = mocap.copy()
    x = np.asarray(travel, dtype=np.float64)
    for index, offset in carrier_offsets(model).items():
        out[:, index, 0] = x + offset
    return out


__all__ = ["EpisodeRecording", "carrier_offsets", "episode_metrics", "record_episode"]
