"""Run the controllers of `regen_mj.control` as policies in the dm-control tasks.

A controller (``output``, ``reset(nsim, dt)``, ``__call__(Observation)``) sees in a task exactly
what it sees in the rollout engine: `ControllerPolicy` asks the task's physics for the
`regen_mj.control.Observation` of the current step (``physics.controller_observation()``) and
returns the controller's command as the action. With a control timestep equal to the physics
timestep the episode is the rollout, bit for bit (tests/test_tasks.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import dm_env
import numpy as np
from dm_control.rl import control

from ..control import Controller
from ..params import ParameterError


class ControllerPolicy:
    """``action = policy(time_step)`` for one `regen_mj.control.Controller` in one environment.

    The controller is reset (``reset(nsim, dt)`` with nsim = the number of struts, dt = the
    control timestep) at every FIRST time step. A controller whose ``output`` is "force" (the
    passive damper, ``active=True`` laws) needs a task loaded with ``task_kwargs={"action":
    "force"}``; one with "current" needs the default ``action="current"``.
    """

    def __init__(self, controller: Controller, environment: control.Environment):
        physics = getattr(environment, "physics", None)
        if not hasattr(physics, "controller_observation"):
            raise ParameterError(
                f"environment physics {type(physics).__name__}: accepted is a regen_mj.tasks physics "
                "(an environment of tasks.load)")
        output = getattr(controller, "output", None)
        if output != physics.action:
            raise ParameterError(
                f"controller output {output!r}: this task takes {physics.action!r}; load it with "
                f"task_kwargs={{'action': {output!r}}}")
        self.controller = controller
        self.environment = environment
        self._shape = environment.action_spec().shape
        self._started = False

    def reset(self) -> None:
        """Reset the controller for a new episode."""
        self.controller.reset(self._shape[0], self.environment.control_timestep())
        self._started = True

    def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
        if time_step.first() or not self._started:
            self.reset()
        command = self.controller(self.environment.physics.controller_observation())
        return np.array(command, dtype=np.float64).reshape(self._shape)


@dataclass
class EpisodeLog:
    """One episode: n agent steps.

    observation: each key (n + 1, ...) from the FIRST time step on; action (n, ...); reward (n,);
    reward_terms: each term (n,) (when the task has ``reward_terms``); info: the physics'
    episode accounts at its end (``physics.energy_accounts()``: with a self-powered vehicle the
    loop's energy accounts over the episode, named as in ``regen-mj run --json``; else empty).
    """

    observation: dict[str, np.ndarray]
    action: np.ndarray
    reward: np.ndarray
    reward_terms: dict[str, np.ndarray]
    info: dict[str, float] = field(default_factory=dict)

    @property
    def episode_return(self) -> float:
        return float(np.sum(self.reward))


def run_episode(environment: control.Environment, policy: Callable[[dm_env.TimeStep], Any], *,
                max_steps: int | None = None) -> EpisodeLog:
    """Reset ``environment`` and step ``policy`` until the episode ends (or ``max_steps``, None or
    an integer >= 0); ParameterError for a policy that is not callable or another max_steps."""
    if not callable(policy):
        raise ParameterError(f"policy = {policy!r}: accepted is a callable, action = policy(time_step)")
    if max_steps is not None:
        from ..validate import integer_at_least

        max_steps = integer_at_least(max_steps, 0, "max_steps")
    task = environment.task
    terms_of = getattr(task, "reward_terms", None)
    time_step = environment.reset()
    observations = {k: [np.array(v)] for k, v in time_step.observation.items()}
    actions, rewards = [], []
    terms: dict[str, list[float]] = {}
    steps = 0
    while not time_step.last() and (max_steps is None or steps < max_steps):
        action = policy(time_step)
        time_step = environment.step(action)
        actions.append(np.array(action))
        rewards.append(time_step.reward)
        for k, v in time_step.observation.items():
            observations[k].append(np.array(v))
        if terms_of is not None:
            for k, v in terms_of(environment.physics).items():
                terms.setdefault(k, []).append(v)
        steps += 1
    return EpisodeLog(
        observation={k: np.stack(v) for k, v in observations.items()},
        action=np.stack(actions) if actions else np.zeros((0,) + environment.action_spec().shape),
        reward=np.array(rewards, dtype=float),
        reward_terms={k: np.array(v) for k, v in terms.items()},
        info=dict(getattr(environment.physics, "energy_accounts", dict)()),
    )
