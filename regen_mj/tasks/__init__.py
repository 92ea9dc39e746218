"""dm-control tasks for ELEMRD suspensions: a registry of domains and `load`.

```python
from regen_mj import tasks
env = tasks.load("quarter_car", "ride", task_kwargs={"random": 0})
time_step = env.reset()
```

Domains are modules with a ``SUITE`` (`registry.TaggedTasks`) of factories
``factory(time_limit=..., random=None, ..., environment_kwargs=None) -> control.Environment``.
To add one, write ``regen_mj/tasks/<domain>.py`` like ``quarter_car.py`` (or ``full_car.py``,
four struts) and add it to ``_DOMAINS`` below. See docs/tasks.md.
"""

from __future__ import annotations

import ctypes.util
import os
import sys
from typing import Any


def _choose_gl_backend() -> None:
    """Pick dm_control's OpenGL backend on a headless Linux machine, before dm_control loads.

    Left alone, dm_control tries GLFW first, which on a machine without a display succeeds at
    import but warns (GLFWError "The DISPLAY environment variable is missing"; an error under
    pytest's filterwarnings=error). With no display we choose as dm_control would after GLFW:
    EGL if libEGL is installed, else OSMesa, else no renderer (the tasks never render). A
    MUJOCO_GL already set, or a display, is respected.
    """
    if "MUJOCO_GL" in os.environ or not sys.platform.startswith("linux"):
        return
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        return
    if ctypes.util.find_library("EGL"):
        os.environ["MUJOCO_GL"] = "egl"
    elif ctypes.util.find_library("OSMesa"):
        os.environ["MUJOCO_GL"] = "osmesa"
    else:
        os.environ["MUJOCO_GL"] = "disabled"


_choose_gl_backend()

from dm_control.rl import control  # noqa: E402  (after the backend choice)

from ..errors import NotFoundError, ParameterError  # noqa: E402
from . import arguments, full_car, quarter_car  # noqa: E402
from .adapter import ControllerPolicy, EpisodeLog, run_episode  # noqa: E402

_DOMAINS = {
    "full_car": full_car,
    "quarter_car": quarter_car,
}


def _tasks(tag: str | None = None) -> tuple[tuple[str, str], ...]:
    out = []
    for domain in sorted(_DOMAINS):
        suite = _DOMAINS[domain].SUITE
        names = suite if tag is None else suite.tagged(tag)
        out.extend((domain, name) for name in names)
    return tuple(out)


ALL_TASKS = _tasks()  # every (domain, task) pair
BENCHMARKING = _tasks("benchmarking")
TASKS_BY_DOMAIN = {d: tuple(t for dd, t in ALL_TASKS if dd == d) for d in sorted(_DOMAINS)}


def load(domain_name: str, task_name: str, task_kwargs: dict[str, Any] | None = None,
         environment_kwargs: dict[str, Any] | None = None, visualize_reward: bool = False) -> control.Environment:
    """The environment of ``task_name`` in ``domain_name``, with `dm_control.suite.load`'s signature.

    Code written for ``dm_control.suite.load`` works unchanged, positional or keyword
    (``load(domain_name="quarter_car", task_name="ride", task_kwargs=..., environment_kwargs=...,
    visualize_reward=...)``). ``task_kwargs`` go to the task factory (``random`` seeds the
    episodes; see docs/tasks.md for the rest); ``environment_kwargs`` to
    `dm_control.rl.control.Environment` (``control_timestep``, ``n_sub_steps``,
    ``flat_observation``, ``legacy_step``), as in the suite (``task_kwargs["environment_kwargs"]``
    too; giving both is refused rather than one silently winning). ``visualize_reward``, a bool,
    is set on ``env.task.visualize_reward`` as the suite does and is otherwise ignored: the models
    have no reward-coloured materials, and the tasks never render through dm_control.

    Every bad argument raises `regen_mj.params.ParameterError` naming it, its value and what is
    accepted: an unknown domain or task (NotFoundError, listing the names that exist), a keyword
    the task or dm_control's Environment does not take, a value outside its range, an episode
    beyond the CLI's work and memory bounds (`regen_mj.limits.check_rollout`).
    """
    if not isinstance(domain_name, str) or domain_name not in _DOMAINS:
        raise NotFoundError("task domain", domain_name, _DOMAINS)
    suite = _DOMAINS[domain_name].SUITE
    if not isinstance(task_name, str) or task_name not in suite:
        raise NotFoundError(f"{domain_name} task", task_name, suite)
    if not arguments.is_bool(visualize_reward):
        raise ParameterError(f"visualize_reward = {visualize_reward!r}: accepted is True or False")
    factory = suite[task_name]
    kwargs = arguments.task_kwargs(factory, task_kwargs, f"{domain_name}/{task_name}")
    if environment_kwargs is not None:
        if "environment_kwargs" in kwargs:
            raise ParameterError("environment_kwargs given twice, as task_kwargs['environment_kwargs'] and as "
                                 "environment_kwargs: accepted is one of them")
        kwargs["environment_kwargs"] = environment_kwargs
    env = factory(**kwargs)
    env.task.visualize_reward = bool(visualize_reward)
    return env


__all__ = ["ALL_TASKS", "BENCHMARKING", "TASKS_BY_DOMAIN", "ControllerPolicy", "EpisodeLog", "load",
           "run_episode"]
