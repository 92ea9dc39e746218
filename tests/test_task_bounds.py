"""Bad task arguments: each one a ParameterError naming it, refused before anything is built.

Before these checks, ``tasks.load("quarter_car", "ride", task_kwargs={"time_limit": 1e9})`` (or
``time_limit=1e6``, ``speed=1e-300``, ``timestep=1e-9``) did not return in 60 s, an unknown
keyword was a TypeError, ``n_sub_steps=0`` a ZeroDivisionError, ``time_limit=True`` a 1 s
episode and ``speed=1e308`` a complaint about ``holding_scale = nan``. The ``no_build`` fixture
makes any road generation fail the test at once, so a check that comes too late (after the
road is drawn, where the long runs spent their time) fails here fast instead of hanging.
"""

from __future__ import annotations

import inspect
import re

import numpy as np
import pytest

from regen_mj import limits, tasks
from regen_mj.errors import ParameterError as ErrorsParameterError
from regen_mj.params import ParameterError
from regen_mj.tasks import full_car, quarter_car

DT = 5e-4
# Short valid episodes of each task (the event tasks need their event inside the time limit).
SHORT = {("quarter_car", "ride"): {"time_limit": 0.1},
         ("quarter_car", "bump"): {"time_limit": 0.5, "start_range": (0.5, 2.0)},
         ("full_car", "ride"): {"time_limit": 0.1},
         ("full_car", "roll_bump"): {"time_limit": 0.7, "event_range": (0.5, 0.6)},
         ("full_car", "pitch_step"): {"time_limit": 0.7, "event_range": (0.5, 0.6)}}


class Built(AssertionError):
    pass


@pytest.fixture
def no_build(monkeypatch):
    """Fail on any road generation: the arguments must be refused before it."""

    def refuse(*args, **kwargs):
        raise Built("a road was generated before the arguments were refused")

    for module, names in ((quarter_car, ("make_road", "bump_profile")), (full_car, ("make_tracks", "event_tracks"))):
        for name in names:
            monkeypatch.setattr(module, name, refuse)
    # The memory bound is what is available now: fix it, so that a machine with more memory does
    # not accept time_limit=1e6 (477 GiB) and draw its road.
    monkeypatch.setattr(limits, "available_memory", lambda: 32 << 30)


def _refused(domain, task, task_kwargs=None, environment_kwargs=None, *, names):
    """load(...) raises ParameterError whose message contains each of ``names`` and "accepted"."""
    with pytest.raises(ParameterError) as info:
        tasks.load(domain, task, task_kwargs=task_kwargs, environment_kwargs=environment_kwargs)
    message = str(info.value)
    for name in names:
        assert name in message, (name, message)
    assert "accepted" in message, message
    assert "\n" not in message
    return message


# -- the measured defects, on every task -----------------------------------------------------------
# (task_kwargs, what the message must name: argument = value)
BAD_TASK_KWARGS = [
    ({"time_limit": 1e9}, ["time_limit = 1000000000.0 s", "1e+11"]),  # work bound
    ({"time_limit": 1e6}, ["time_limit = 1000000.0 s", "memory"]),  # memory bound
    ({"speed": 1e-300}, ["speed = 1e-300 m/s"]),  # the road's margin: 1e304 samples
    ({"timestep": 1e-9}, ["timestep = 1e-09 s"]),
    ({"speed": 1e308}, ["speed = 1e+308 m/s"]),  # was: holding_scale = nan
    ({"time_limit": True}, ["time_limit = True"]),  # was: a 1 s episode
    ({"speed": True}, ["speed = True"]),
    ({"timestep": False}, ["timestep = False"]),
    ({"road_seed": 2**70}, ["road_seed = 1180591620717411303424", str(2**63 - 1)]),
    ({"privileged": "yes"}, ["privileged = 'yes'"]),
    ({"random": "abc"}, ["random = 'abc'"]),  # was: numpy's TypeError
    ({"random": True}, ["random = True"]),
    ({"scales": {"yaw_rate_scale": 1.0}}, ["'yaw_rate_scale'", "comfort_scale"]),  # was: accepted
    ({"scales": {"comfort_scale": True}}, ["scales['comfort_scale'] = True"]),
    ({"scales": "big"}, ["scales = 'big'"]),
    ({"reward_weights": {"comfort": True, "road_holding": 0.0, "energy": 0.0}}, ["reward_weights"]),
    ({"action": np.array([1.0])}, ["action = "]),
    ({"engine": 5}, ["engine = 5"]),
    ({"road_spacing": 1e-12}, ["road_spacing = 1e-12 m"]),  # 2e14 road samples
    ({"bogus": 1}, ["'bogus'", "time_limit, random"]),  # was: TypeError
]


@pytest.mark.parametrize("domain,task", tasks.ALL_TASKS)
@pytest.mark.parametrize("kwargs,names", BAD_TASK_KWARGS, ids=lambda v: repr(v)[:40])
def test_bad_task_kwargs_are_parameter_errors_naming_them(no_build, domain, task, kwargs, names):
    if "reward_weights" in kwargs and domain == "full_car":
        kwargs = {"reward_weights": {"comfort": True, "attitude": 0.0, "road_holding": 0.0, "energy": 0.0}}
    _refused(domain, task, {**SHORT[domain, task], **kwargs}, names=names)


BAD_ENVIRONMENT_KWARGS = [
    ({"bogus": 1}, ["'bogus'", "control_timestep, n_sub_steps"]),  # was: TypeError
    ({"n_sub_steps": 0}, ["n_sub_steps'] = 0"]),  # was: ZeroDivisionError
    ({"n_sub_steps": 2.0}, ["n_sub_steps'] = 2.0"]),
    ({"n_sub_steps": True}, ["n_sub_steps'] = True"]),
    ({"n_sub_steps": 10**9}, ["n_sub_steps'] = 1000000000"]),
    ({"control_timestep": 7e-4}, ["control_timestep'] = 0.0007 s", "multiple"]),
    ({"control_timestep": 100.0}, ["control_timestep'] = 100.0 s", "time limit"]),
    ({"control_timestep": float("nan")}, ["control_timestep'] = nan"]),
    ({"control_timestep": 5e-3, "n_sub_steps": 10}, ["one of them"]),
    ({"flat_observation": "yes"}, ["flat_observation'] = 'yes'"]),
    ({"time_limit": 1.0}, ["'time_limit'", "task_kwargs"]),
]


@pytest.mark.parametrize("domain,task", [("quarter_car", "ride"), ("full_car", "roll_bump")])
@pytest.mark.parametrize("kwargs,names", BAD_ENVIRONMENT_KWARGS, ids=lambda v: repr(v)[:40])
def test_bad_environment_kwargs_are_parameter_errors_naming_them(no_build, domain, task, kwargs, names):
    _refused(domain, task, SHORT[domain, task], kwargs, names=names)


@pytest.mark.parametrize("domain,task,kwargs,names", [
    ("quarter_car", "bump", {"start_range": "ab"}, ["start_range = 'ab' m"]),  # was: ValueError from float
    ("quarter_car", "bump", {"start_range": 5.0}, ["start_range = 5.0 m"]),  # was: TypeError
    ("quarter_car", "bump", {"height": True}, ["height = True"]),
    ("quarter_car", "ride", {"vehicle": "default"}, ["vehicle = 'default'"]),
    ("quarter_car", "ride", {"road": "C"}, ["road = 'C'"]),
    ("full_car", "roll_bump", {"event_range": 5}, ["event_range = 5 s"]),
    ("full_car", "ride", {"params": "default"}, ["params = 'default'"]),
    ("full_car", "ride", {"coherence": ["iso"]}, ["coherence = ['iso']"]),
])
def test_bad_task_specific_kwargs(no_build, domain, task, kwargs, names):
    _refused(domain, task, {**SHORT[domain, task], **kwargs}, names=names)


def test_load_arguments_themselves(no_build):
    _refused("quarter_car", "ride", ["time_limit", 1.0], names=["task_kwargs = ['time_limit', 1.0]"])
    _refused("quarter_car", "ride", {"time_limit": 0.1}, ["control_timestep"], names=["environment_kwargs = "])
    with pytest.raises(ParameterError, match=re.escape("visualize_reward = 'yes'")):
        tasks.load("quarter_car", "ride", {"time_limit": 0.1}, visualize_reward="yes")
    with pytest.raises(ParameterError, match="given twice"):
        tasks.load("quarter_car", "ride", {"time_limit": 0.1, "environment_kwargs": {}}, {})
    with pytest.raises(ParameterError, match="task domain"):
        tasks.load(["quarter_car"], "ride")


def test_the_task_factories_check_as_load_does(no_build):
    """The bounds are the constructors', not only load's: a direct factory call is refused too."""
    for factory in (quarter_car.ride, quarter_car.bump, full_car.ride, full_car.roll_bump, full_car.pitch_step):
        with pytest.raises(ParameterError, match=re.escape("time_limit = 1000000000.0 s")):
            factory(time_limit=1e9)
        with pytest.raises(ParameterError, match=re.escape("n_sub_steps'] = 0")):
            factory(environment_kwargs={"n_sub_steps": 0})
    # A RunConfig built by hand that RunConfig itself takes (2e9 steps, below MAX_SIM_STEPS) but whose
    # road would not fit in memory: the task class refuses it.
    config = quarter_car._episode_config(1e6, 20.0, DT, None, None)
    with pytest.raises(ParameterError, match="GiB of memory"):
        quarter_car.Ride(config, quarter_car.default_vehicle())


def test_the_bound_is_the_clis(monkeypatch):
    """The tasks use regen_mj.limits' bound (the CLI's), not one of their own: lowered to 2000
    simulation-steps it takes a 0.1 s episode (200 steps + 500 road samples past the end, x 2
    road arrays: 1400) and refuses a 0.6 s one (3400)."""
    monkeypatch.setattr(limits, "MAX_SIM_STEPS", 2000)
    tasks.load("quarter_car", "ride", {"time_limit": 0.1})
    with pytest.raises(ParameterError, match="at most 2e\\+03"):
        tasks.load("quarter_car", "ride", {"time_limit": 0.6})


def test_parameter_error_is_the_errors_module_one():
    assert ParameterError is ErrorsParameterError


# -- what still works ------------------------------------------------------------------------------
def test_load_has_suite_loads_signature():
    params = inspect.signature(tasks.load).parameters
    assert list(params) == ["domain_name", "task_name", "task_kwargs", "environment_kwargs", "visualize_reward"]
    assert [params[k].default for k in list(params)[2:]] == [None, None, False]


@pytest.mark.parametrize("domain,task", tasks.ALL_TASKS)
def test_suite_style_keywords_load_and_step(domain, task):
    """dm_control.suite.load's call, all by keyword; environment_kwargs reach the Environment and
    visualize_reward is kept on the task (it changes nothing else)."""
    env = tasks.load(domain_name=domain, task_name=task, task_kwargs={"random": 3, **SHORT[domain, task]},
                     environment_kwargs={"n_sub_steps": 4, "flat_observation": True}, visualize_reward=True)
    assert env.task.visualize_reward is True
    assert env.control_timestep() == pytest.approx(4 * DT)
    time_step = env.reset()
    assert list(time_step.observation) == ["observations"]  # flat_observation applied
    time_step = env.step(np.full(env.action_spec().shape, 0.5))
    assert np.isfinite(time_step.reward) and 0.0 <= time_step.reward <= 1.0
    assert env.physics.step_index == 4


def test_environment_kwargs_inside_task_kwargs_as_the_suite_allows():
    env = tasks.load("quarter_car", "ride", task_kwargs={"time_limit": 0.05, "environment_kwargs":
                                                          {"control_timestep": 1e-3}})
    assert env.control_timestep() == pytest.approx(1e-3)
    assert env.task.visualize_reward is False


@pytest.mark.parametrize("domain,task", tasks.ALL_TASKS)
def test_a_valid_load_still_runs_an_episode(domain, task):
    env = tasks.load(domain, task, {"random": 1, "road_seed": 2**63 - 1, "privileged": np.bool_(True),
                                    **SHORT[domain, task]},
                     {"control_timestep": np.float64(5e-3)})
    time_step = env.reset()
    steps = 0
    while not time_step.last():
        time_step = env.step(np.zeros(env.action_spec().shape))
        steps += 1
    assert steps == round(SHORT[domain, task]["time_limit"] / 5e-3)
    assert env.task.road_seed == 2**63 - 1


def test_a_speed_beyond_the_tire_bound_is_refused_with_or_without_scales():
    """speed=1e300 is refused for its default scales; with every scale given it is refused by the
    plugins' bound on the tire's speed (regen_mj/plugin/config_bounds.toml), naming speed."""
    with pytest.raises(ParameterError, match=re.escape("speed = 1e+300 m/s")):
        tasks.load("quarter_car", "ride", {"speed": 1e300, "time_limit": 0.01})
    scales = {"comfort_scale": 1.0, "holding_scale": 1.0, "power_scale": 1.0}
    with pytest.raises(ParameterError, match=re.escape("config speed = '1e+300' (RunConfig.speed)")):
        tasks.load("quarter_car", "ride", {"speed": 1e300, "time_limit": 0.01, "scales": scales})


def test_adapter_arguments():
    from regen_mj.control import make_controller

    env = tasks.load("quarter_car", "ride", {"time_limit": 0.05})
    with pytest.raises(ParameterError, match="max_steps = True"):
        tasks.run_episode(env, lambda time_step: np.zeros(1), max_steps=True)
    with pytest.raises(ParameterError, match="policy = 3"):
        tasks.run_episode(env, 3)
    with pytest.raises(ParameterError, match="environment physics NoneType"):
        tasks.ControllerPolicy(make_controller("skyhook"), "env")
    assert tasks.run_episode(env, lambda time_step: np.zeros(1), max_steps=np.int64(2)).action.shape == (2, 1)


def test_bump_height_is_bounded_by_the_wheel():
    """Catches a bump taller than the wheel (the tire is a point contact) running on: height 1e9 m
    ended the episode with the body 13.6 km up, 2 m with it 39 m up (adversarial round)."""
    for height in (2.0, 1e9):
        with pytest.raises(ParameterError, match=re.escape(f"height = {height!r} m: accepted range is above 0 to "
                                                           "the wheel radius, 0.3 m")):
            tasks.load("quarter_car", "bump", {"height": height, "random": 0})
    tasks.load("quarter_car", "bump", {"height": 0.1, "random": 0})
