"""Benchmarks: our closed loops against bare MuJoCo on the same model (issue 11's speed figures).

`run_native_report` (``regen-mj bench``, the default ``--engine native``) gives every figure in
one call, with the load average (the machine is shared):

* closed-loop batch (`run_native_bench`): the native engine's batch (plugin law, every metric
  summed in C, nothing recorded, Python once a simulation) against one bare open-loop
  `mujoco.rollout` call of the numpy engine's model replaying the controls of a recorded closed
  loop, state and sensors recorded (``ratio``, goal <= 1.1), and against bare rollouts of the
  native model itself, recorded and not (what the plugin law costs);
* one run (`run_single_bench`): a native run, compile included, per physics step against raw
  ``mj_step`` (goal <= 1.5);
* a dm-control task step (`run_task_bench`) against the raw physics steps it contains plus
  dm_control's own overhead, measured as a null task on the same model (goal <= 2).

`run_bench` (``--engine python``): the numpy engine's closed loop (ELEMRD law and controller in
numpy between `Batch.step()` calls) against bare `mujoco.rollout` replaying the same controls.
Both sides of every ratio step the same compiled quarter car, the same number of simulations and
steps, on the same thread count, in one process, alternating repetitions so that machine noise
hits both; the best of each counts.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import mujoco
import mujoco.rollout
import numpy as np

from .control import Controller
from .model import build_quarter_car
from .params import VehicleParams
from .rollout import RunConfig, BatchStepper, _simulate, make_road


@dataclass(frozen=True)
class BenchResult:
    nsim: int
    nsteps: int
    nthread: int
    repeats: int
    batch_steps_per_second: float  # simulation-steps per second, closed loop on Batch
    rollout_steps_per_second: float  # simulation-steps per second, open-loop mujoco.rollout
    ratio: float  # rollout / batch throughput (cost ratio)
    batch_bare_steps_per_second: float  # Batch.step() in a Python loop, no work between steps
    ratio_bare: float  # rollout / bare Batch.step throughput: the floor for ``ratio``

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def run_bench(
    *,
    nsim: int = 256,
    duration: float = 2.0,
    dt: float = 5e-4,
    nthread: int | None = None,
    repeats: int = 3,
    controller: Controller | None = None,
    progress: bool | None = None,
) -> BenchResult:
    """Time both paths ``repeats`` times each, interleaved; report the best of each.

    ``progress``: `regen_mj.progress.Progress` ``enabled`` (None: unless ``--quiet``).
    """
    from regen_mj.controllers import ConstantCurrent  # the benchmark's controller; imported only here

    from .progress import Progress

    nthread = nthread or os.cpu_count() or 1
    controller = controller or ConstantCurrent(1.0)
    vehicle = VehicleParams()
    config = RunConfig(duration=duration, dt=dt, warmup=0.0)
    road = make_road(config, 0)
    qcm = build_quarter_car(vehicle, road=road, timestep=dt)
    model, nsteps = qcm.model, config.nsteps
    road_index = np.zeros(nsim, dtype=np.int64)

    # Open-loop inputs: a recorded closed-loop trajectory's forces, the road, the carrier x.
    initial, control, spec = _open_loop_inputs(qcm, config, road, controller, nsim)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    datas = [mujoco.MjData(model) for _ in range(nthread)]
    state_out = np.empty((nsim, nsteps, mujoco.mj_stateSize(model, full)))
    sensor_out = np.empty((nsim, nsteps, model.nsensordata))

    batch_times: list[float] = []
    rollout_times: list[float] = []
    bare_times: list[float] = []
    bar = Progress(f"bench ({nsim} sims x {nsteps} steps)", 3 * repeats, unit="timings", enabled=progress)
    with bar, mujoco.rollout.Rollout(nthread=nthread) as roller:
        for k in range(repeats):
            # Each label names what runs next; the count moves when a timing ends.
            bar.update(1 if k else 0, label=f"repeat {k + 1}/{repeats}: closed loop on Batch")
            stepper = BatchStepper(qcm, nsim, nthread)
            t0 = time.perf_counter()
            _simulate(qcm, stepper, controller, config, [road], road_index, [0] * nsim, False, False)
            batch_times.append(time.perf_counter() - t0)

            bar.update(1, label=f"repeat {k + 1}/{repeats}: mujoco.rollout")
            t0 = time.perf_counter()
            roller.rollout(model, datas, initial, control, control_spec=spec,
                           state=state_out, sensordata=sensor_out)
            rollout_times.append(time.perf_counter() - t0)
            bar.update(1)
            bar.update(1, label=f"repeat {k + 1}/{repeats}: bare Batch.step")

            stepper = BatchStepper(qcm, nsim, nthread)
            step = stepper.batch.step
            t0 = time.perf_counter()
            for _ in range(nsteps):
                step()
            bare_times.append(time.perf_counter() - t0)
        bar.update(1, label="done")

    steps = nsim * nsteps
    batch_rate = steps / min(batch_times)
    rollout_rate = steps / min(rollout_times)
    return BenchResult(
        nsim=nsim,
        nsteps=nsteps,
        nthread=nthread,
        repeats=repeats,
        batch_steps_per_second=batch_rate,
        rollout_steps_per_second=rollout_rate,
        ratio=rollout_rate / batch_rate,
        batch_bare_steps_per_second=steps / min(bare_times),
        ratio_bare=rollout_rate * min(bare_times) / steps,
    )


@dataclass(frozen=True)
class NativeBenchResult:
    """The native engine (`regen_mj.native`) against bare `mujoco.rollout`, one process, same threads."""

    controller: str
    nsim: int
    nsteps: int
    nthread: int
    repeats: int
    native_steps_per_second: float  # closed loop: plugin law + state recording + the metrics
    rollout_steps_per_second: float  # bare open-loop mujoco.rollout of the numpy engine's model
    ratio: float  # rollout / native throughput: the cost of the closed loop (goal <= 1.1)
    native_model_rollout_steps_per_second: float  # bare mujoco.rollout of the native model itself
    ratio_native_model: float  # rollout / native-model rollout throughput: what the plugin law costs
    # The same two ratios in CPU seconds (all threads of the process): steadier than wall time
    # on a machine shared with other work, which takes cores away from both sides unevenly.
    ratio_cpu: float = float("nan")
    ratio_native_model_cpu: float = float("nan")
    # The native model's bare rollout with nothing recorded (state and sensordata None): the
    # plugin law's cost alone, the floor of the closed loop, which records nothing either.
    ratio_native_model_unrecorded: float = float("nan")
    ratio_native_model_unrecorded_cpu: float = float("nan")
    load_average: tuple = ()  # (1, 5, 15 min) after the timings: the machine is shared

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def _open_loop_inputs(qcm, config, road, controller, nsim):
    """The numpy engine's model replaying a recorded closed loop: (initial states, controls, spec)."""
    model, nsteps, dt = qcm.model, config.nsteps, config.dt
    reference = _simulate(qcm, BatchStepper(qcm, 1, 1), controller, config, [road],
                          np.zeros(1, dtype=np.int64), [0], True, False)
    spec = mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS
    control = np.zeros((nsim, nsteps, mujoco.mj_stateSize(model, spec)))
    control[:, :, qcm.elemrd_actuator] = reference.log["force"][:, 0]
    control[:, :, qcm.tire_actuator] = reference.log["road_height"][:, 0]
    control[:, :, model.nu] = config.speed * np.arange(nsteps) * dt  # carrier mocap x
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, qcm.keyframe)
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    initial = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, data, initial, full)
    return np.tile(initial, (nsim, 1)), control, spec


def run_native_bench(
    *,
    controller_name: str = "lqr-paper",
    nsim: int = 1024,
    duration: float = 2.0,
    dt: float = 5e-4,
    nthread: int | None = None,
    repeats: int = 3,
    progress: bool | None = None,
) -> NativeBenchResult:
    """Time the native closed loop and bare `mujoco.rollout` ``repeats`` times each, interleaved.

    The paper's vehicle (as the numpy bench). The bare rollout replays the controls of a recorded
    closed loop of the same controller on the numpy engine's model (no law: precomputed forces),
    recording state and sensors every step; the native closed loop computes the law and every
    metric in the plugin and records nothing (`native._simulate` with ``sums_only``: nothing
    else is needed). Beside them the native model's own bare rollout, recorded and not. Best
    of each, in wall and in CPU time.
    """
    from . import native
    from .control import make_controller

    nthread = nthread or os.cpu_count() or 1
    vehicle = VehicleParams()
    kwargs = {} if controller_name in ("passive", "constant-current") else {"vehicle": vehicle}
    if controller_name == "constant-current":
        kwargs = {"current": 1.0}
    make = lambda: make_controller(controller_name, **kwargs)  # noqa: E731
    config = RunConfig(duration=duration, dt=dt, warmup=0.0)
    road = make_road(config, 0)
    plain = build_quarter_car(vehicle, road=road, timestep=dt)
    initial, control, spec = _open_loop_inputs(plain, config, road, make(), nsim)
    nsteps = config.nsteps
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state_out = np.empty((nsim, nsteps, mujoco.mj_stateSize(plain.model, full)))
    sensor_out = np.empty((nsim, nsteps, plain.model.nsensordata))
    law = native.native_law(make(), nsim, dt)
    own = native.build_native_quarter_car(vehicle, [road], config.speed, dt, law.name, law.saturate)
    own_data = mujoco.MjData(own.model)
    mujoco.mj_resetDataKeyframe(own.model, own_data, own.keyframe)
    own_initial = np.empty(mujoco.mj_stateSize(own.model, full))
    mujoco.mj_getState(own.model, own_data, own_initial, full)
    own_initial = np.tile(own_initial, (nsim, 1))
    own_state = np.empty((nsim, nsteps, own_initial.shape[1]))
    own_sensor = np.empty((nsim, nsteps, own.model.nsensordata))
    datas = [mujoco.MjData(plain.model) for _ in range(nthread)]
    own_datas = [mujoco.MjData(own.model) for _ in range(nthread)]
    road_index = np.zeros(nsim, dtype=np.int64)

    from .progress import Progress

    bar = Progress(f"bench {controller_name} ({nsim} sims x {nsteps} steps)", 3 * repeats,
                   unit="timings", enabled=progress)  # three timed paths a repeat
    native_times, rollout_times, own_times, unrecorded_times = [], [], [], []
    own_models = [own.model] * nsim
    with mujoco.rollout.Rollout(nthread=nthread) as roller, bar:
        for _ in range(repeats):
            controller = make()
            native_times.append(_timed(  # as the numpy bench: the compiled model and road are reused
                native._simulate, own, controller, config, [road], road_index, [0] * nsim, False, nthread,
                sums_only=True))
            bar.update(1)
            rollout_times.append(_timed(roller.rollout, plain.model, datas, initial, control, control_spec=spec,
                                        state=state_out, sensordata=sensor_out))
            bar.update(1)
            own_times.append(_timed(roller.rollout, own.model, own_datas, own_initial, None, nstep=nsteps,
                                    state=own_state, sensordata=own_sensor))
            unrecorded_times.append(_timed(roller.rollout, own_models, own_datas, own_initial, None, nstep=nsteps,
                                           skip_checks=True))  # outputs None: nothing recorded
            bar.update(1)

    steps = nsim * nsteps
    (native_wall, native_cpu), (rollout_wall, rollout_cpu), (own_wall, own_cpu), (bare_wall, bare_cpu) = (
        _best(t) for t in (native_times, rollout_times, own_times, unrecorded_times))
    return NativeBenchResult(
        controller=controller_name, nsim=nsim, nsteps=nsteps, nthread=nthread, repeats=repeats,
        native_steps_per_second=steps / native_wall, rollout_steps_per_second=steps / rollout_wall,
        ratio=native_wall / rollout_wall, native_model_rollout_steps_per_second=steps / own_wall,
        ratio_native_model=own_wall / rollout_wall, ratio_cpu=native_cpu / rollout_cpu,
        ratio_native_model_cpu=own_cpu / rollout_cpu, ratio_native_model_unrecorded=bare_wall / rollout_wall,
        ratio_native_model_unrecorded_cpu=bare_cpu / rollout_cpu, load_average=tuple(os.getloadavg()),
    )


def _timed(work, *args, **kwargs) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the whole process) of ``work(*args, **kwargs)``."""
    wall, cpu = time.perf_counter(), time.process_time()
    work(*args, **kwargs)
    return time.perf_counter() - wall, time.process_time() - cpu


def _mj_steps(model: mujoco.MjModel, data: mujoco.MjData, nsteps: int) -> None:
    """``nsteps`` calls of raw ``mujoco.mj_step`` from a Python loop."""
    step = mujoco.mj_step
    for _ in range(nsteps):
        step(model, data)


def _best(times: list[tuple[float, float]]) -> tuple[float, float]:
    """The least wall time and the least CPU time of the repeats (each on its own)."""
    return min(t[0] for t in times), min(t[1] for t in times)


def run_single_bench(*, controller_name: str = "lqr-paper", duration: float = 60.0, dt: float = 5e-4,
                     repeats: int = 3) -> dict:
    """One run of ``controller_name`` from the public API (`regen_mj.run`, which puts every
    shipped law in the plugin; paper vehicle, the paper's 60 s) against raw mj_step, per physics
    step [s]. The run is timed whole: validation, road, model compile, law setup and stepping.

    ``raw_mj_step_python`` is ``mujoco.mj_step`` called from a Python loop on the numpy engine's
    model (the figure issue 11 quotes); ``raw_mj_step_c`` the same steps inside one bare
    `mujoco.rollout` call (MuJoCo's own C loop, state recorded). Best of ``repeats``.
    """
    from . import engine
    from .control import make_controller

    vehicle = VehicleParams()
    kwargs = {"current": 1.0} if controller_name == "constant-current" else (
        {} if controller_name == "passive" else {"vehicle": vehicle})
    config = RunConfig(duration=duration, dt=dt, warmup=0.0)
    road = make_road(config, 0)
    plain = build_quarter_car(vehicle, road=road, timestep=dt)
    nsteps = config.nsteps
    initial, control, spec = _open_loop_inputs(plain, config, road, make_controller(controller_name, **kwargs), 1)
    run_times, python_times, c_times = [], [], []
    for _ in range(repeats):
        controller = make_controller(controller_name, **kwargs)
        run_times.append(_timed(engine.run, controller, config, vehicle, record=False, road=road))
        m, d = plain.model, mujoco.MjData(plain.model)
        mujoco.mj_resetDataKeyframe(m, d, plain.keyframe)
        python_times.append(_timed(_mj_steps, m, d, nsteps))
        c_times.append(_timed(mujoco.rollout.rollout, m, mujoco.MjData(m), initial, control, control_spec=spec))
    (run_wall, run_cpu), (python_wall, python_cpu), (c_wall, c_cpu) = (
        _best(t) for t in (run_times, python_times, c_times))
    return {"controller": controller_name, "nsteps": nsteps, "native_run_per_step_s": run_wall / nsteps,
            "raw_mj_step_python_s": python_wall / nsteps, "raw_mj_step_c_s": c_wall / nsteps,
            "ratio_python": run_wall / python_wall, "ratio_c": run_wall / c_wall,
            "ratio_python_cpu": run_cpu / python_cpu, "ratio_c_cpu": run_cpu / c_cpu}


class _NullTask:
    """dm_control's own overhead: a task that writes the action into ctrl, observes one number
    and rewards 0 (built lazily: dm_control loads only when the task bench runs)."""

    def __new__(cls, actuators=(0,)):
        from dm_control.rl import control
        from dm_env import specs

        class NullTask(control.Task):
            def initialize_episode(self, physics):
                pass

            def before_step(self, action, physics):
                physics.data.ctrl[list(actuators)] = action

            def get_observation(self, physics):
                import collections

                return collections.OrderedDict(qpos=physics.data.qpos[:1].copy())

            def get_reward(self, physics):
                return 0.0

            def action_spec(self, physics):
                n = len(actuators)
                return specs.BoundedArray((n,), np.float64, np.zeros(n), np.full(n, 1.5))

        return NullTask()


def run_task_bench(*, steps: int = 400, repeats: int = 3, control_timestep: float = 5e-3,
                   python_engine: bool = True, domain: str = "quarter_car") -> dict:
    """A dm-control ``quarter_car/ride`` step (default engine: native; the paper's vehicle is not
    used, the task's default vehicle is) against the raw physics steps it contains plus
    dm_control's own overhead: a `dm_control.rl.control.Environment` with a null task (action
    into ctrl, one observation, reward 0) on a dm_control Physics of the same native model,
    same control timestep. Also the raw steps alone (``mj_step(m, d, n)``, MuJoCo's C loop) and,
    with ``python_engine``, the task on the numpy engine. ``steps`` agent steps a timing,
    interleaved, best of ``repeats``; constant action 0.8 A. Seconds per agent step.
    ``domain`` "full_car": ``full_car/ride``, the null task writing the four ELEMRD ctrls."""
    from . import tasks  # first: it picks dm_control's GL backend before dm_control loads

    from dm_control import mujoco as dm_mujoco
    from dm_control.rl import control

    limit = steps * control_timestep + 1.0
    env_kwargs = {"control_timestep": control_timestep}
    task_env = tasks.load(domain, "ride", task_kwargs={"random": 0, "time_limit": limit},
                          environment_kwargs=env_kwargs)
    envs = {"task": task_env}
    if python_engine:
        envs["task_python"] = tasks.load(domain, "ride", environment_kwargs=env_kwargs,
                                         task_kwargs={"random": 0, "time_limit": limit, "engine": "python"})
    model = task_env.physics.model
    actuators = np.atleast_1d(task_env.physics._corners.elemrd_actuator).tolist()
    envs["null"] = control.Environment(dm_mujoco.Physics.from_model(model), _NullTask(actuators), time_limit=limit,
                                       **env_kwargs)
    nsub = int(round(control_timestep / task_env.physics.timestep()))
    raw_model = model.ptr
    raw_data = mujoco.MjData(raw_model)
    action = np.full(len(actuators), 0.8)
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in (*envs, "raw")}

    def agent_steps(step) -> None:
        for _ in range(steps):
            step(action)

    def raw_steps() -> None:
        for _ in range(steps):
            mujoco.mj_step(raw_model, raw_data, nsub)

    for _ in range(repeats):
        for name, env in envs.items():
            env.reset()
            times[name].append(_timed(agent_steps, env.step))
        mujoco.mj_resetData(raw_model, raw_data)
        raw_data.ctrl[actuators] = 0.8
        times["raw"].append(_timed(raw_steps))
    best = {name: _best(t) for name, t in times.items()}
    per = {name: wall / steps for name, (wall, _) in best.items()}
    cpu = {name: c for name, (_, c) in best.items()}
    out = {"domain": domain, "sub_steps": nsub, "agent_steps": steps, "task_step_s": per["task"], "null_task_step_s": per["null"],
           "raw_steps_s": per["raw"], "dm_control_overhead_s": per["null"] - per["raw"],
           "ratio": per["task"] / per["null"], "ratio_raw": per["task"] / per["raw"],
           "ratio_cpu": cpu["task"] / cpu["null"]}
    if python_engine:
        out.update(task_python_step_s=per["task_python"], ratio_python=per["task_python"] / per["null"],
                   ratio_python_cpu=cpu["task_python"] / cpu["null"])
    return out


BENCH_CONTROLLERS = ("lqr-paper", "skyhook")  # issue 11's closed-loop batch figures
BENCH_NSIMS = (64, 1024)


def run_native_report(*, controllers=BENCH_CONTROLLERS, nsims=BENCH_NSIMS, duration: float = 2.0,
                      nthread: int | None = None, repeats: int = 3, single_controller: str = "lqr-paper",
                      single_duration: float = 60.0, task_steps: int = 400,
                      progress: bool | None = None) -> dict:
    """Every speed figure of issue 11 in one call: the native closed-loop batch of each of
    ``controllers`` at each of ``nsims`` against bare `mujoco.rollout` (`run_native_bench`),
    one native run of ``single_controller`` against raw mj_step (`run_single_bench`), and a
    dm-control task step against its raw physics steps plus dm_control's overhead
    (`run_task_bench`); with the load average before and after (the machine is shared)."""
    load_before = os.getloadavg()
    batch = [run_native_bench(controller_name=name, nsim=n, duration=duration, nthread=nthread, repeats=repeats,
                              progress=progress).as_dict() for name in controllers for n in nsims]
    single = run_single_bench(controller_name=single_controller, duration=single_duration, repeats=repeats)
    task = run_task_bench(steps=task_steps, repeats=repeats) if task_steps > 0 else None
    full = run_task_bench(steps=task_steps, repeats=repeats, domain="full_car") if task_steps > 0 else None
    return {"engine": "native", "cpu_count": os.cpu_count(), "load_average_before": list(load_before),
            "load_average_after": list(os.getloadavg()), "batch": batch, "single": single, "task": task,
            "task_full_car": full}


def format_native_report(report: dict) -> str:
    """The report of `run_native_report` as Markdown tables (the README's speed table)."""
    lines = [f"{report['cpu_count']} cores; load average (1, 5, 15 min) "
             f"{', '.join(f'{v:.1f}' for v in report['load_average_before'])} before, "
             f"{', '.join(f'{v:.1f}' for v in report['load_average_after'])} after", "",
             "| closed-loop batch | nsim | native [sim-steps/s] | bare rollout [sim-steps/s] | ratio (goal <= 1.1) "
             "| ratio, CPU time | bare rollout of the native model / bare rollout (wall, CPU) "
             "| the same, nothing recorded (wall, CPU) |",
             "|---|---|---|---|---|---|---|---|"]
    for b in report["batch"]:
        lines.append(f"| {b['controller']} | {b['nsim']} | {b['native_steps_per_second']:.3g} | "
                     f"{b['rollout_steps_per_second']:.3g} | {b['ratio']:.2f} | {b['ratio_cpu']:.2f} | "
                     f"{b['ratio_native_model']:.2f}, {b['ratio_native_model_cpu']:.2f} | "
                     f"{b.get('ratio_native_model_unrecorded', float('nan')):.2f}, "
                     f"{b.get('ratio_native_model_unrecorded_cpu', float('nan')):.2f} |")
    s = report["single"]
    lines += ["", "| one run | steps | run [us/step] | raw mj_step, Python loop [us] | ratio (goal <= 1.5) "
              "| ratio, CPU time | raw mj_step in rollout [us] | ratio (wall, CPU) |", "|---|---|---|---|---|---|---|---|",
              f"| {s['controller']} | {s['nsteps']} | {1e6 * s['native_run_per_step_s']:.2f} | "
              f"{1e6 * s['raw_mj_step_python_s']:.2f} | {s['ratio_python']:.2f} | {s['ratio_python_cpu']:.2f} | "
              f"{1e6 * s['raw_mj_step_c_s']:.2f} | {s['ratio_c']:.2f}, {s['ratio_c_cpu']:.2f} |"]
    steps = [t for t in (report.get("task"), report.get("task_full_car")) if t]
    if steps:
        lines += ["", "| dm-control step | sub-steps | task [us] | null task (raw steps + dm_control) [us] "
                  "| ratio (goal <= 2) | ratio, CPU time | raw steps [us] | task, python engine [us] (ratio wall, CPU) |",
                  "|---|---|---|---|---|---|---|---|"]
    for t in steps:
        python = (f"{1e6 * t['task_python_step_s']:.1f} ({t['ratio_python']:.2f}, {t['ratio_python_cpu']:.2f})"
                  if "task_python_step_s" in t else "-")
        lines.append(f"| {t.get('domain', 'quarter_car')}/ride | {t['sub_steps']} | {1e6 * t['task_step_s']:.1f} | "
                     f"{1e6 * t['null_task_step_s']:.1f} | {t['ratio']:.2f} | {t['ratio_cpu']:.2f} | "
                     f"{1e6 * t['raw_steps_s']:.1f} | {python} |")
    return "\n".join(lines)


def cmd_bench(args, *, max_threads: int, dumps) -> int:
    """``regen-mj bench``: the bounds, the timings of `run_native_report` (``--engine native``)
    or `run_bench` for each controller and nsim (``--engine python``), and the output."""
    from .errors import ParameterError
    from .limits import BENCH_BYTES_PER_SIM_STEP, check_memory, check_work, steps_of

    nsims, controllers = list(args.nsim), list(args.controller)
    if min(nsims) < 1 or args.repeats < 1 or not 0 <= args.nthread <= max_threads or args.task_steps < 0:
        raise ParameterError(f"bench: accepted ranges are --nsim >= 1, --repeats >= 1, --nthread 0 to "
                             f"{max_threads}, --task-steps >= 0 (got {' '.join(map(str, nsims))}, "
                             f"{args.repeats}, {args.nthread}, {args.task_steps})")
    from .control import make_controller

    for name in controllers + ([args.single_controller] if args.engine == "native" else []):
        make_controller(name, **({"current": 1.0} if name == "constant-current" else {}))  # NotFoundError
    steps = steps_of(args.duration, 5e-4)  # the benches' timestep
    options = (f"--nsim {' '.join(map(str, nsims))}, --controller {' '.join(controllers)}, "
               f"--duration {args.duration:g} s, --repeats {args.repeats}")
    check_work(4.0 * sum(nsims) * len(controllers) * steps * args.repeats, "bench", options)  # four paths
    check_memory(float(max(nsims)) * steps * BENCH_BYTES_PER_SIM_STEP, "bench", options)
    if args.engine == "native":
        single_steps = steps_of(args.single_duration, 5e-4)
        check_work(float(single_steps) * args.repeats, "bench", f"--single-duration {args.single_duration:g} s")
        check_work(10.0 * args.task_steps * args.repeats * 3, "bench", f"--task-steps {args.task_steps}")
        report = run_native_report(controllers=controllers, nsims=nsims, duration=args.duration,
                                   nthread=args.nthread or None, repeats=args.repeats,
                                   single_controller=args.single_controller, single_duration=args.single_duration,
                                   task_steps=args.task_steps)
        print(dumps(report) if args.json else format_native_report(report))
        return 0
    batch = []
    for name in controllers:
        for n in nsims:
            kwargs = {"current": 1.0} if name == "constant-current" else {}
            result = run_bench(nsim=n, duration=args.duration, nthread=args.nthread or None,
                               repeats=args.repeats, controller=make_controller(name, **kwargs)).as_dict()
            batch.append({"controller": name, **result})
    report = {"engine": "python", "cpu_count": os.cpu_count(), "load_average": list(os.getloadavg()),
              "batch": batch}
    if args.json:
        print(dumps(report))
    else:
        for result in batch:
            for key, value in result.items():
                print(f"{key:>26}  {value:.4g}" if isinstance(value, float) else f"{key:>26}  {value}")
    return 0
