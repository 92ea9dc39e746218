"""The one entry to a rollout: `run`, `run_batch`, `run_full_car`, `run_full_car_batch`.

The ELEMRD plugin is the damper on the stepping path (`regen_mj.native`). Every shipped law with
a native form (`regen_mj.plugin.laws`: constant current, passive, skyhook, groundhook, hybrid,
LQR, PID, clipped) runs inside it, with no Python between physics steps (about 1.1x raw
`mj_step`); any other controller of the coil current (ADD, the preview LQR, a Kalman LQR, a
sensed law, a policy) runs in Python and writes the current into ctrl, which the plugin's
``current`` law reads (`regen_mj.native.PluginPlant`). ``engine="python"`` is the numpy reference
instead (`StrutDrive` computes the force in Python; the oracle the plugin is tested against,
docs/native.md: the two agree to about 1e-13 relative), and the only engine of an ideal force
output without a native form (no ELEMRD). The arguments are validated once, here.
"""

from __future__ import annotations

from typing import Callable, Sequence

from .control import Controller
from .params import ParameterError, VehicleParams, default_vehicle
from .plugin.laws import native_name
from .road import RoadProfile, RoadStream
from .road_tracks import TwoTrackRoad
from .rollout import Block, Rollout, RunConfig, check_run_arguments

ENGINES = ("native", "python")


def choose(controller: Controller, engine: str | None = None) -> str:
    """The engine ``controller`` runs on: ``engine``, or (None) "native" wherever the plugin can
    carry the ELEMRD (a law with a native form runs inside it; any other controller of the coil
    current runs in Python and writes the current into ctrl) and "python" for an ideal force
    output without a native form (no ELEMRD at all). ParameterError for an unknown engine, or
    "native" asked of such a force output."""
    if engine is not None and engine not in ENGINES:
        raise ParameterError(f"engine = {engine!r}: accepted are {', '.join(map(repr, ENGINES))} or None")
    plugin = native_name(controller) is not None or getattr(controller, "output", None) == "current"
    if engine is None:
        return "native" if plugin else "python"
    if engine == "native" and not plugin:
        what = getattr(controller, "name", type(controller).__name__)
        raise ParameterError(
            f"controller {what!r} outputs a force and has no native law (an ideal actuator: no ELEMRD "
            "for the plugin to run); use engine 'python'")
    return engine


def _full_car_arguments(controller, config, params, road=None):
    """The full car's arguments checked as the quarter car's are (a ParameterError naming the
    argument), before any road is drawn; returns (controller, config, params) with the defaults."""
    from . import validate
    from .full_car import FullCarParams, default_full_car
    from .full_car_rollout import passive_controller

    config = config if config is not None else RunConfig()
    validate.instance(config, RunConfig, "config")
    params = params if params is not None else default_full_car()
    validate.instance(params, FullCarParams, "params")
    if road is not None:
        validate.instance(road, TwoTrackRoad, "road")
    controller = controller if controller is not None else passive_controller(params)
    validate.controller(controller)
    return controller, config, params


def _bounded(config: RunConfig, nsim: int, nroads: int, what: str) -> None:
    """The CLI's work and memory bounds (`regen_mj.limits.check_rollout`) for an API call: a
    ParameterError saying the bound, before any road is drawn (a 1e6 s run drew its road for
    minutes, then ran out of memory)."""
    from .limits import check_rollout

    check_rollout(config.duration, config.dt, nsim=nsim, nroads=nroads, what=what, speed=config.speed,
                  spacing=config.road_spacing)


def _population(nsim, seeds) -> int:
    """How many simulations a batch asks for (nsim checked as an integer >= 1 first)."""
    from .validate import integer_at_least

    if nsim is not None:
        return integer_at_least(nsim, 1, "nsim")
    return len(seeds) if seeds is not None and hasattr(seeds, "__len__") else 1


def _threads(nthread: int | None) -> int | None:
    """None (all cores) or an integer >= 0 (0: all cores, as `mujoco.batch.Batch`)."""
    if nthread is None:
        return None
    from .validate import integer_at_least

    return integer_at_least(nthread, 0, "nthread") or None


def run(controller: Controller, config: RunConfig | None = None, vehicle: VehicleParams | None = None, *,
        record: bool = True, progress: bool | None = None, road: RoadProfile | None = None,
        sink: Callable[[Block], None] | None = None, engine: str | None = None) -> Rollout:
    """One quarter-car rollout (``vehicle`` None: the default vehicle; ``VehicleParams()`` is the
    paper's model as printed). ``road`` overrides the profile drawn from ``config.seed``;
    ``sink`` gets every `Block` of steps as the run goes; ``record`` keeps the whole log
    (`Rollout.log`). ``progress``: True/False forces the bar on stderr on/off, None shows it for
    long runs. ``engine``: see `choose`."""
    config = config or RunConfig()
    vehicle = vehicle or default_vehicle()
    check_run_arguments(controller, config, vehicle)
    if road is not None and not isinstance(road, (RoadProfile, RoadStream)):
        raise ParameterError(f"road = {road!r}: accepted is a regen_mj.road.RoadProfile or RoadStream, or None")
    if sink is not None and not callable(sink):
        raise ParameterError(f"sink = {sink!r}: accepted is a callable taking a regen_mj.rollout.Block, or None")
    _bounded(config, 1, 1, "regen_mj.run")
    if choose(controller, engine) == "native":
        from . import native

        return native.run(controller, config, vehicle, record=record, road=road, sink=sink, progress=progress)
    from . import rollout

    return rollout.run(controller, config, vehicle, record=record, progress=progress, road=road, sink=sink)


def run_batch(controller: Controller, config: RunConfig | None = None, vehicle: VehicleParams | None = None, *,
              seeds: Sequence[int] | None = None, nsim: int | None = None, nthread: int | None = None,
              record: bool = False, progress: bool | None = None, sink: Callable[[Block], None] | None = None,
              engine: str | None = None) -> Rollout:
    """Many quarter-car rollouts at once: simulation i drives on the road of ``seeds[i]`` (equal
    seeds share one profile: common random roads; ``seeds`` None: ``nsim`` simulations on
    ``config.seed``). Controller options may be arrays of length nsim (a population). Simulation i
    equals `run` with that seed. ``nthread`` None or 0: all cores. Without ``record`` and ``sink``
    the native engine sums the metrics inside the plugin (`regen_mj.native.run_batch`'s
    ``plugin_sums``)."""
    from . import validate

    config = config or RunConfig()
    vehicle = vehicle or default_vehicle()
    check_run_arguments(controller, config, vehicle)
    threads = _threads(nthread)
    _bounded(config, _population(nsim, seeds), 1, "regen_mj.run_batch")  # before a list of nsim seeds
    seed_list, unique, _ = validate.batch_seeds(seeds, nsim, config.seed)
    if sink is not None and not callable(sink):
        raise ParameterError(f"sink = {sink!r}: accepted is a callable taking a regen_mj.rollout.Block, or None")
    _bounded(config, len(seed_list), len(unique), "regen_mj.run_batch")
    if choose(controller, engine) == "native":
        from . import native

        return native.run_batch(controller, config, vehicle, seeds=seeds, nsim=nsim, nthread=threads,
                                record=record, progress=progress, sink=sink,
                                plugin_sums=not record and sink is None)
    from . import rollout

    return rollout.run_batch(controller, config, vehicle, seeds=seeds, nsim=nsim, nthread=threads or 0,
                             record=record, progress=progress, sink=sink)


def run_full_car(controller: Controller | None = None, config: RunConfig | None = None, params=None, *,
                 coherence: str = "iso", scenario: str = "iso", road: TwoTrackRoad | None = None,
                 rear_lag: float | None = None, record: bool = True, progress: bool | None = None,
                 sink: Callable[[Block], None] | None = None, engine: str | None = None) -> Rollout:
    """One full-car rollout (controller None: the passive dampers per axle; ``params`` None:
    `regen_mj.full_car.default_full_car`); the arguments as
    `regen_mj.full_car_rollout.run_full_car`, ``engine`` as `choose`."""
    controller, config, params = _full_car_arguments(controller, config, params, road)
    _bounded(config, 1, 2, "regen_mj.run_full_car")
    if choose(controller, engine) == "native":
        from . import native

        return native.run_full_car(controller, config, params, coherence=coherence, scenario=scenario, road=road,
                                   rear_lag=rear_lag, record=record, progress=progress, sink=sink)
    from . import full_car_rollout

    return full_car_rollout.run_full_car(controller, config, params, coherence=coherence, scenario=scenario,
                                         road=road, rear_lag=rear_lag, record=record, progress=progress, sink=sink)


def run_full_car_batch(controller: Controller | None = None, config: RunConfig | None = None, params=None, *,
                       seeds: Sequence[int] | None = None, nsim: int | None = None, nthread: int | None = None,
                       coherence: str = "iso", scenario: str = "iso", rear_lag: float | None = None,
                       record: bool = False, progress: bool | None = None, engine: str | None = None) -> Rollout:
    """Many full-car rollouts at once (controller options arrays of 4 nsim, corner-major); the
    arguments as `regen_mj.full_car_rollout.run_full_car_batch`, ``engine`` as `choose`."""
    controller, config, params = _full_car_arguments(controller, config, params)
    threads = _threads(nthread)
    from . import validate

    _bounded(config, _population(nsim, seeds), 2, "regen_mj.run_full_car_batch")
    seed_list, unique, _ = validate.batch_seeds(seeds, nsim, config.seed)
    _bounded(config, len(seed_list), 2 * len(unique), "regen_mj.run_full_car_batch")
    if choose(controller, engine) == "native":
        from . import native

        return native.run_full_car_batch(controller, config, params, seeds=seeds, nsim=nsim, nthread=threads,
                                         coherence=coherence, scenario=scenario, rear_lag=rear_lag, record=record,
                                         progress=progress)
    from . import full_car_rollout

    return full_car_rollout.run_full_car_batch(controller, config, params, seeds=seeds, nsim=nsim,
                                               nthread=threads or 0, coherence=coherence, scenario=scenario,
                                               rear_lag=rear_lag, record=record, progress=progress)
