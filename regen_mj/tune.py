"""NSGA-II tuning of a controller's parameters on the paper's problem (sections 5.1-5.2).

    minimise   (sigma_BA(x), sigma_DTL(x))                  sprung-mass acceleration and
                                                            dynamic tire load RMS
    subject to sigma_BA(x)  <= sigma_BA,passive
               sigma_DTL(x) <= (ms + mt) g / 3
               max |zs - zt| <= stroke limit (0.04 m)

over the controller's parameters x (LQR: q1, q2, q3; searched on a log scale), then pick the
Pareto solution with the best psi = 0.65 (BA_p - BA)/BA_p + 0.35 (DTL_p - DTL)/DTL_p.

How it is evaluated: every generation's whole population is ONE batched rollout, one parameter
set per simulation: on the native engine (`regen_mj.native.run_batch`, the default for every law
with a native form) that is one `mujoco.rollout` call per chunk with the laws' parameters in the
plugin states and the metrics summed in C, no Python between physics steps; Python controllers
go through the numpy engine (`regen_mj.rollout.run_batch`). The roads are common random roads: every
candidate, and the passive reference, drive on the same road realisations (seeds ``seed``,
``seed + 1``, ...), so candidates differ only by their parameters. With several roads a
candidate's RMS is over all of them (the root of the mean of the per-road mean squares: one long
realisation cut into pieces) and its peak stroke is the largest. The constraints go to pymoo
normalised by their bounds (``value / bound - 1 <= 0``) so that none dominates the violation sum.

Divergence: a candidate whose simulation diverges (MuJoCo's warning counters, a non-finite state)
stops the whole tuning with `regen_mj.errors.SimulationError` (exit status 3), before anything is
written: a diverged candidate never yields weights. Vehicles and timesteps that cannot be
integrated are refused before the first generation (`regen_mj.stability`). The time fractions
outside the model's valid regime (stroke, lift-off, actuator saturation) are reported for every
candidate beside the metrics; the stroke constraint above already makes a candidate that
exceeds the stroke infeasible.

Determinism: ``seed`` seeds pymoo (its operators draw from numpy's global generator, which pymoo
seeds in ``setup``) and decides the road seeds; the same seed gives the same front and choice.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .control import Controller, make_controller
from .metrics import psi as psi_score
from .params import GRAVITY, ParameterError, VehicleParams, default_vehicle
from .rollout import RunConfig, run_batch
from .serialize import jsonable
from .tune_space import Factory, Parameter, SearchSpace  # noqa: F401  (Factory: re-exported, regen_mj.tune.Factory stays valid)

OBJECTIVES = ("sma_rms", "dtl_rms")  # minimised [m/s^2], [N]
CONSTRAINTS = ("sma_rms", "dtl_rms", "sws_peak")  # each <= its bound (see `limits`)
# --comfort: which body-acceleration RMS is the comfort objective, passive constraint and psi term.
COMFORT_METRICS = {"unweighted": "sma_rms", "wk": "sma_wk_rms"}  # wk: ISO 2631-1 weighted
REPORTED = ("sma_rms", "sma_wk_rms", "vdv", "crest_factor", "dtl_rms", "sws_rms", "sws_peak",
            "power_generated_rms", "power_generated_peak",
            "power_load_rms", "power_load_peak",
            "force_mr_rms", "force_em_rms", "sws_over_limit_fraction", "lift_off_fraction",
            "actuator_saturation_fraction")
_MEAN_SQUARE = ("sma_rms", "sma_wk_rms", "dtl_rms", "sws_rms", "power_generated_rms", "power_load_rms",
                "force_mr_rms", "force_em_rms")


def comfort_key(comfort: str) -> str:
    """The metric name of a --comfort choice ("unweighted": sma_rms, "wk": sma_wk_rms)."""
    if comfort not in COMFORT_METRICS:
        raise ParameterError(f"comfort {comfort!r}: accepted are {', '.join(COMFORT_METRICS)}")
    return COMFORT_METRICS[comfort]


def objectives(comfort: str = "unweighted") -> tuple[str, str]:
    """The two minimised metrics: the comfort RMS of ``comfort`` and the DTL RMS."""
    return (comfort_key(comfort), "dtl_rms")


def constraint_keys(comfort: str = "unweighted") -> tuple[str, str, str]:
    """The constrained metrics: the comfort RMS (<= passive), DTL RMS, stroke peak."""
    return (comfort_key(comfort), "dtl_rms", "sws_peak")
_PEAK = ("sws_peak", "power_generated_peak", "power_load_peak")
_MEAN = ("sws_over_limit_fraction", "lift_off_fraction", "actuator_saturation_fraction")  # time fractions


def _constant_current_factory(values: Mapping[str, np.ndarray], vehicle: VehicleParams) -> Controller:
    return make_controller("constant-current", current=values["current"],
                           max_current=vehicle.elemrd.max_current)


def _passive_factory(values: Mapping[str, np.ndarray], vehicle: VehicleParams) -> Controller:
    return make_controller("passive", damping=values["damping"])


def search_space(name: str, vehicle: VehicleParams | None = None) -> SearchSpace:
    """The documented search space of a controller name (docs/tuning.md says why these bounds)."""
    vehicle = vehicle or default_vehicle()
    if name == "lqr":
        # Two decades either side of the paper's point (q1 = 3.157e6, q2 = 2.931e7, q3 = 1.118e11).
        return SearchSpace("lqr", (
            Parameter("q1", 3e4, 3e8, unit="weight on SMA^2 [1/(m/s^2)^2]"),
            Parameter("q2", 3e5, 3e9, unit="weight on SWS^2 [1/m^2]"),
            Parameter("q3", 1e9, 1e13, unit="weight on tire deflection^2 [1/m^2]"),
        ), note="log10 bounds: the paper's weights +- 2 decades; K depends only on q2/q1, q3/q1")
    if name == "pid":
        return _pid_space(vehicle)
    if name == "constant-current":
        return SearchSpace("constant-current", (Parameter("current", 0.0, 1.5, log=False, unit="A"),),
                           factory=_constant_current_factory, note="the MR coil current range")
    if name == "passive":
        return SearchSpace("passive", (Parameter("damping", 100.0, 2e4, unit="N s/m"),),
                           factory=_passive_factory, note="ideal viscous damper, 100 to 20000 N s/m")
    if name in LAW_SPACES:
        from regen_mj.controllers.spaces import search_space as law_space

        return law_space(name, vehicle)
    raise ParameterError(f"controller {name!r}: accepted are {', '.join(TUNABLE)}")


def _pid_space(vehicle: VehicleParams) -> SearchSpace:
    # Gains of controllers/pid.py (a PID on the sprung-mass velocity, F_ideal = kp zs' + ki z_I +
    # kd zs''); its defaults are kp = sqrt(Ks ms) = 2615 N s/m, ki = 0.1 Ks, kd = 0.1 ms. The
    # bounds span about a decade and a half either side; kd stays below ms / 2 because its
    # one-step-old acceleration feedback alternates with ratio kd / ms per step.
    car = vehicle.car
    return SearchSpace("pid", (
        Parameter("kp", 1e2, 3e4, unit="N s/m"),
        Parameter("ki", 1e1, 1e5, unit="N/m"),
        Parameter("kd", 1.0, 0.5 * car.sprung_mass, unit="kg"),
    ), note="log10 bounds around the defaults of controllers/pid.py; kd < ms / 2; tau_i fixed at its default")


LAW_SPACES = ("add", "sh-add", "lqr-preview", "lqr-kalman")  # controllers/spaces.py
TUNABLE = ("lqr", "pid", "constant-current", "passive") + LAW_SPACES


# -- evaluation -------------------------------------------------------------------------------
def limits(vehicle: VehicleParams, passive: Mapping[str, float],
           comfort: str = "unweighted") -> dict[str, float]:
    """The constraint bounds: sigma_BA,passive [m/s^2] (Wk-weighted with comfort = "wk"),
    (ms + mt) g / 3 [N], stroke limit [m]."""
    car = vehicle.car
    key = comfort_key(comfort)
    return {key: float(passive[key]),
            "dtl_rms": (car.sprung_mass + car.unsprung_mass) * GRAVITY / 3.0,
            "sws_peak": car.stroke_limit}


def _combine(metrics: Mapping[str, np.ndarray], ncand: int, nroads: int) -> dict[str, np.ndarray]:
    """(ncand * nroads,) per-simulation metrics, candidate-major, to (ncand,) over all roads."""
    out = {}
    for key in _MEAN_SQUARE:
        out[key] = np.sqrt(np.mean(np.square(metrics[key].reshape(ncand, nroads)), axis=1))
    for key in _PEAK:
        out[key] = np.max(metrics[key].reshape(ncand, nroads), axis=1)
    for key in _MEAN:  # equal-length roads: the fraction of all their time
        out[key] = np.mean(metrics[key].reshape(ncand, nroads), axis=1)
    # VDV of the roads end to end (fourth-power sum); crest factor = largest peak / pooled RMS.
    out["vdv"] = np.sum(metrics["vdv"].reshape(ncand, nroads) ** 4, axis=1) ** 0.25
    peak = np.max((metrics["crest_factor"] * metrics["sma_wk_rms"]).reshape(ncand, nroads), axis=1)
    out["crest_factor"] = np.divide(peak, out["sma_wk_rms"], out=np.zeros(ncand), where=out["sma_wk_rms"] > 0)
    return out


ENGINES = ("native", "python")


def resolve_engine(space: SearchSpace, vehicle: VehicleParams, engine: str | None = None) -> str:
    """The engine a tuning of ``space`` runs on: `regen_mj.engine.choose` for one candidate of
    it (None: "native" where the controller has a native form, else "python"). Raises
    ParameterError for an unknown engine or "native" with a Python-only controller."""
    from .engine import choose

    if engine is not None and engine not in ENGINES:
        raise ParameterError(f"engine {engine!r}: accepted are {', '.join(ENGINES)}")
    if engine == "python":
        return engine
    probe = space.build({p.name: np.array([p.from_search(0.5 * (p.to_search(p.low) + p.to_search(p.high)))])
                         for p in space.parameters}, vehicle)
    return choose(probe, engine)


def evaluate(
    space: SearchSpace,
    values: Mapping[str, np.ndarray],
    config: RunConfig,
    vehicle: VehicleParams,
    road_seeds: Sequence[int],
    *,
    nthread: int = 0,
    engine: str | None = None,
    engine_resolved: bool = False,
) -> dict[str, np.ndarray]:
    """Metrics of ``n`` parameter sets (``values``: name -> (n,)) in one batch: name -> (n,).

    Every set drives on every road of ``road_seeds``; simulation ``i * nroads + j`` is set ``i`` on
    road ``j``. ``engine`` as `resolve_engine` (None: native where the law has a native form);
    ``engine_resolved``: ``engine`` is what `resolve_engine` gave for this space and vehicle
    (`tune` resolves it once; the probe builds a controller, an LQR's solve included).
    A plain function of its arguments (all picklable), so a batch can run in another process.
    The result does not depend on how a population is split into batches (bit for bit).
    """
    nroads = len(road_seeds)
    n = len(next(iter(values.values())))
    per_sim = {k: np.repeat(np.asarray(v, dtype=float), nroads) for k, v in values.items()}
    controller = space.build(per_sim, vehicle)
    seeds = [s for _ in range(n) for s in road_seeds]
    if (engine if engine_resolved else resolve_engine(space, vehicle, engine)) == "native":
        from .native import run_batch as native_batch

        # The metrics summed in the plugin (C) and read once a chunk: no Python per step or block.
        result = native_batch(controller, config, vehicle, seeds=seeds, nthread=nthread or None,
                              plugin_sums=True)
    else:
        result = run_batch(controller, config, vehicle, seeds=seeds, nthread=nthread)
    return _combine(result.metrics, n, nroads)


class _Evaluator:
    """`evaluate` on one batch, or split over ``workers`` processes (one batch each, 1 thread).

    Splitting is exact: the batch engine's per-simulation results do not depend on which batch a
    simulation runs in, so the metrics are bit-identical to one batch. It pays off when the
    per-step Python work of a batch (controller, ELEMRD law, thread-pool round trip), not
    MuJoCo's stepping, dominates: small populations on few cores.
    """

    def __init__(self, space: SearchSpace, config: RunConfig, vehicle: VehicleParams,
                 road_seeds: Sequence[int], *, nthread: int, workers: int, engine: str | None = None,
                 dask: str | None = None):
        self.args = (space, config, vehicle, list(road_seeds))
        self.nthread, self.workers, self.engine = nthread, workers, engine
        self.pool = None
        if dask is not None:  # the same split over a Dask cluster's workers (regen_mj/distributed.py)
            from .distributed import executor

            self.pool = executor(dask)
            self.workers = self.pool.workers
        elif workers > 1:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            import os

            from .procs import worker_initializer

            # spawn, not fork: the parent already runs MuJoCo thread pools. The initializer has
            # each worker killed when this process dies (SIGKILL included, regen_mj/procs.py).
            self.pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"),
                                            initializer=worker_initializer, initargs=(os.getpid(),))

    def __call__(self, values: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        n = len(next(iter(values.values())))
        if self.pool is None or n < 2:
            return evaluate(*self.args[:1], values, *self.args[1:], nthread=self.nthread, engine=self.engine,
                            engine_resolved=self.engine in ENGINES)
        parts = np.array_split(np.arange(n), min(self.workers, n))
        futures = [self.pool.submit(evaluate, self.args[0], {k: np.asarray(v)[idx] for k, v in values.items()},
                                    *self.args[1:], nthread=1, engine=self.engine,
                                    engine_resolved=self.engine in ENGINES) for idx in parts]
        results = [f.result() for f in futures]
        return {k: np.concatenate([r[k] for r in results]) for k in results[0]}

    def close(self, *, terminate: bool = False) -> None:
        """Shut the pool down; ``terminate`` (an error or a signal): kill the workers first
        instead of waiting for their batches."""
        if self.pool is None:
            return
        pool, self.pool = self.pool, None
        if terminate:
            for process in list(getattr(pool, "_processes", {}).values()):
                if process.is_alive():
                    process.kill()
            pool.shutdown(wait=True, cancel_futures=True)
        else:
            pool.shutdown()


def evaluate_passive(config: RunConfig, vehicle: VehicleParams, road_seeds: Sequence[int],
                     *, nthread: int = 0, engine: str | None = None) -> dict[str, float]:
    """The passive reference (``vehicle.car.passive_damping``) on the same roads, combined
    (``engine``: as the tuning's; the passive damper has a native law)."""
    space = search_space("passive")
    out = evaluate(space, {"damping": np.array([vehicle.car.passive_damping])}, config, vehicle,
                   road_seeds, nthread=nthread, engine=engine)
    return {k: float(v[0]) for k, v in out.items()}


# -- result -------------------------------------------------------------------------------------
@dataclass
class TuneResult:
    """What a tuning run found. Population arrays are (n, ...) over the final population."""

    space: SearchSpace
    config: RunConfig
    vehicle: VehicleParams
    seed: int
    pop: int
    gens: int
    road_seeds: list[int]
    passive: dict[str, float]
    bounds: dict[str, float]  # constraint bounds (see `limits`)
    params: np.ndarray  # (n, nparam) controller units
    metrics: dict[str, np.ndarray]  # REPORTED keys, (n,)
    constraints: np.ndarray  # (n, 3) value / bound - 1, feasible when all <= 0
    feasible: np.ndarray  # (n,) bool
    rank: np.ndarray  # (n,) non-domination rank among feasible (0 = front), -1 infeasible
    psi: np.ndarray  # (n,)
    chosen: int  # index of the chosen solution
    history_params: np.ndarray  # (nevals, nparam) every evaluated candidate
    history_metrics: dict[str, np.ndarray]  # (nevals,)
    history_generation: np.ndarray  # (nevals,) 1-based generation of each evaluation
    wall_seconds: float
    sim_steps: int
    workers: int = 1  # simulation-steps run (candidates x roads x steps, plus the passive runs)
    comfort: str = "unweighted"  # COMFORT_METRICS key: the comfort objective
    engine: str = "native"  # the engine the candidates ran on (`resolve_engine`)

    @property
    def objectives(self) -> tuple[str, str]:
        return objectives(self.comfort)

    @property
    def constraint_keys(self) -> tuple[str, str, str]:
        return constraint_keys(self.comfort)

    @property
    def chosen_params(self) -> dict[str, float]:
        return {name: float(self.params[self.chosen, k]) for k, name in enumerate(self.space.names)}

    @property
    def chosen_feasible(self) -> bool:
        return bool(self.feasible[self.chosen])

    def chosen_metrics(self) -> dict[str, float]:
        out = {k: float(v[self.chosen]) for k, v in self.metrics.items()}
        out["psi"] = float(self.psi[self.chosen])
        return out

    def front_order(self) -> np.ndarray:
        """Indices of the rank-0 solutions, by increasing sigma_BA (the comfort objective)."""
        front = np.flatnonzero(self.rank == 0)
        return front[np.argsort(self.metrics[self.objectives[0]][front], kind="stable")]

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary (tune.json)."""
        import pymoo

        return {
            "controller": self.space.controller,
            "comfort": self.comfort, "objectives": list(self.objectives),
            "parameters": [{"name": p.name, "low": p.low, "high": p.high, "log": p.log, "unit": p.unit}
                           for p in self.space.parameters],
            "search_note": self.space.note,
            "seed": self.seed, "pop": self.pop, "gens": self.gens, "road_seeds": self.road_seeds,
            "config": self.config.describe(),
            "vehicle": dataclasses.asdict(self.vehicle),  # what was tuned (the car and its ELEMRD)
            "passive": self.passive,
            "constraint_bounds": self.bounds,
            "chosen": {"parameters": self.chosen_params, "metrics": self.chosen_metrics(),
                       "feasible": self.chosen_feasible},
            "front_size": int(np.sum(self.rank == 0)),
            "evaluations": int(len(self.history_generation)),
            "workers": self.workers,
            "engine": self.engine,
            "wall_seconds": self.wall_seconds,
            "sim_steps": self.sim_steps,
            "sim_steps_per_second": self.sim_steps / self.wall_seconds if self.wall_seconds > 0 else None,
            "pymoo": pymoo.__version__,
        }

    # -- files ----------------------------------------------------------------------------------
    def write(self, out: str | Path, *, plot: bool = True,
              metadata: Mapping[str, Any] | None = None) -> list[Path]:
        """DIR/pareto.csv, DIR/evaluations.csv, DIR/weights.toml, DIR/tune.json (+ DIR/pareto.png).

        ``metadata`` (e.g. the command that ran) is added to the weights file's [metadata].
        """
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        paths = [self.write_pareto(out / "pareto.csv"), self.write_evaluations(out / "evaluations.csv"),
                 self.write_weights(out / "weights.toml", metadata)]
        summary = out / "tune.json"
        summary.write_text(json.dumps(jsonable(self.describe()), indent=2, allow_nan=False) + "\n")
        paths.append(summary)
        if plot:
            paths.append(plot_front(self, out / "pareto.png"))
        return paths

    def write_pareto(self, path: Path) -> Path:
        """Final population, front first: rank, feasible, chosen, parameters, metrics, g, psi."""
        order = np.lexsort((self.metrics[self.objectives[0]], np.where(self.rank < 0, np.iinfo(np.int64).max, self.rank)))
        names = self.space.names
        header = ["rank", "feasible", "chosen", *names, *REPORTED,
                  *(f"g_{c}" for c in self.constraint_keys), "psi"]
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for i in order:
                w.writerow([int(self.rank[i]), int(self.feasible[i]), int(i == self.chosen),
                            *(repr(float(v)) for v in self.params[i]),
                            *(repr(float(self.metrics[k][i])) for k in REPORTED),
                            *(repr(float(g)) for g in self.constraints[i]), repr(float(self.psi[i]))])
        return path

    def write_evaluations(self, path: Path) -> Path:
        names = self.space.names
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["generation", *names, *REPORTED])
            for i, gen in enumerate(self.history_generation):
                w.writerow([int(gen), *(repr(float(v)) for v in self.history_params[i]),
                            *(repr(float(self.history_metrics[k][i])) for k in REPORTED)])
        return path

    def write_weights(self, path: Path, extra: Mapping[str, Any] | None = None) -> Path:
        """The chosen solution, readable by ``regen-mj run --controller NAME --weights FILE``."""
        metadata = {
            "made_by": "regen-mj tune",
            **dict(extra or {}),
            "seed": self.seed, "pop": self.pop, "gens": self.gens, "road_seeds": self.road_seeds,
            "road_class": self.config.road.road_class, "speed": self.config.speed,
            "duration": self.config.duration, "dt": self.config.dt, "warmup": self.config.warmup,
            **{f"tuned_{k}": v for k, v in self.chosen_metrics().items()},
            "comfort": self.comfort,
            **{f"passive_{k}": v for k, v in self.passive.items() if k in OBJECTIVES or k in self.objectives},
            "feasible": self.chosen_feasible,
        }
        # The front itself (by increasing sigma_BA), so that figures can be redrawn from a preset.
        front = self.front_order()
        for k, name in enumerate(self.space.names):
            metadata[f"front_{name}"] = [float(v) for v in self.params[front, k]]
        for key in dict.fromkeys(OBJECTIVES + self.objectives):
            metadata[f"front_{key}"] = [float(v) for v in self.metrics[key][front]]
        metadata["front_psi"] = [float(v) for v in self.psi[front]]
        write_weights_file(path, self.space.controller, self.chosen_params, metadata)
        return path


def write_weights_file(path: Path, controller: str, params: Mapping[str, float],
                       metadata: Mapping[str, Any]) -> None:
    """Through ``controllers.weights.write_weights`` (the format the CLI reads)."""
    from regen_mj.controllers.weights import write_weights

    write_weights(path, controller, dict(params), metadata=dict(metadata))


# -- the optimiser --------------------------------------------------------------------------------
def nondominated_rank(objectives: np.ndarray, feasible: np.ndarray) -> np.ndarray:
    """Non-domination rank (0 = front) of the feasible rows of ``objectives`` (n, m); -1 otherwise."""
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    rank = np.full(len(objectives), -1, dtype=np.int64)
    idx = np.flatnonzero(feasible)
    if len(idx):
        for r, front in enumerate(NonDominatedSorting().do(objectives[idx])):
            rank[idx[front]] = r
    return rank


def choose(psi: np.ndarray, rank: np.ndarray, constraints: np.ndarray) -> int:
    """Best psi on the feasible front; with no feasible solution, the least violation."""
    front = np.flatnonzero(rank == 0)
    if len(front):
        return int(front[np.argmax(psi[front])])  # argmax: the first of equal scores
    violation = np.sum(np.maximum(constraints, 0.0), axis=1)
    return int(np.argmin(violation))


def tune(
    space: SearchSpace | str,
    config: RunConfig | None = None,
    vehicle: VehicleParams | None = None,
    *,
    pop: int = 64,
    gens: int = 50,
    seed: int = 0,
    roads: int = 1,
    nthread: int = 0,
    workers: int = 1,
    progress: bool | None = None,
    comfort: str = "unweighted",
    engine: str | None = None,
    dask: str | None = None,
) -> TuneResult:
    """Run NSGA-II (pymoo) on the paper's problem; see the module docstring.

    ``comfort`` = "wk" puts the ISO 2631-1 Wk-weighted RMS ``sma_wk_rms`` in place of ``sma_rms``
    in the comfort objective, the passive constraint and psi's comfort term.

    ``workers`` > 1 splits each generation's batch over that many processes (`_Evaluator`); the
    result is bit-identical to ``workers = 1``; ``dask`` (a ``--dask`` address) splits it over a
    Dask cluster's workers instead, with the same result. ``engine``: "native", "python" or None
    (native where the controller has a native law, `resolve_engine`); the passive reference runs
    on the same engine. The two engines' objectives agree to about 1e-13 relative (not bit for
    bit), so a front can differ between them where NSGA-II's choices are that close. ``progress``: True/False forces progress on
    stderr on/off (`regen_mj.progress`); None shows it unless ``--quiet``.
    """
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.optimize import minimize

    config = config or RunConfig(duration=30.0)
    vehicle = vehicle or default_vehicle()
    space = search_space(space, vehicle) if isinstance(space, str) else space
    for name, value, lo in (("pop", pop, 4), ("gens", gens, 1), ("roads", roads, 1), ("workers", workers, 1),
                            ("nthread", nthread, 0)):
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool) and value >= lo):
            raise ParameterError(f"{name} = {value!r}: accepted range is an integer >= {lo}")
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise ParameterError(f"seed = {seed!r}: accepted range is an integer >= 0")
    if dask is not None:
        from .distributed import parse_address

        parse_address(dask)  # a malformed address is bad input, refused before any work
        if workers != 1:
            raise ParameterError(f"workers = {workers} with dask = {dask!r}: accepted is one of them "
                                 "(the Dask cluster's workers split the batch)")
    from .limits import EVALUATION_BYTES, check_memory, check_rollout

    # Bounded before anything runs: gens = 10**23 would otherwise run (and grow the history) for ever.
    check_rollout(config.duration, config.dt, nsim=pop * roads, nroads=roads, runs=gens + 1,
                  what=f"tune (pop {pop} x gens {gens} x roads {roads})", speed=config.speed)
    check_memory(float(pop) * gens * EVALUATION_BYTES, "tune's evaluation history", f"pop {pop} x gens {gens}")
    road_seeds = [int(seed) + k for k in range(roads)]
    goal, bounded = objectives(comfort), constraint_keys(comfort)
    engine = resolve_engine(space, vehicle, engine)

    t0 = time.perf_counter()
    passive = evaluate_passive(config, vehicle, road_seeds, nthread=nthread, engine=engine)
    bounds = limits(vehicle, passive, comfort)
    history: list[tuple[int, np.ndarray, dict[str, np.ndarray]]] = []
    params = space.parameters

    from .progress import Progress

    bar = Progress(f"tune {space.controller} ({pop} x {roads} road(s) x {config.duration:g} s)", gens,
                   unit="gens", enabled=progress)

    class _Problem(Problem):
        def __init__(self) -> None:
            super().__init__(n_var=len(params), n_obj=2, n_ieq_constr=3,
                             xl=np.array([p.to_search(p.low) for p in params], dtype=float),
                             xu=np.array([p.to_search(p.high) for p in params], dtype=float))

        def _evaluate(self, x, out, *args, **kwargs):
            x = np.array(x, dtype=float)
            inside = np.clip(x, self.xl, self.xu)  # pymoo keeps offspring in bounds; guard round-off
            real = np.column_stack([p.from_search(inside[:, k]) for k, p in enumerate(params)])
            m = evaluator({p.name: real[:, k] for k, p in enumerate(params)})
            history.append((len(history) + 1, x, real, m))
            out["F"] = np.column_stack([m[k] for k in goal])
            out["G"] = np.column_stack([m[k] / bounds[k] - 1.0 for k in bounded])
            bar.update(1)

    evaluator = _Evaluator(space, config, vehicle, road_seeds, nthread=nthread, workers=workers, engine=engine,
                           dask=dask)
    finished = False
    try:
        res = minimize(_Problem(), NSGA2(pop_size=pop), ("n_gen", gens), seed=int(seed), verbose=False)
        finished = True
    finally:
        evaluator.close(terminate=not finished)
        bar.close()
    wall = time.perf_counter() - t0

    # Final-population metrics come from the history (pymoo does not re-evaluate survivors).
    real, metrics = _lookup(history, np.atleast_2d(res.pop.get("X")))
    constraints = np.column_stack([metrics[k] / bounds[k] - 1.0 for k in bounded])
    feasible = np.all(constraints <= 0.0, axis=1)
    rank = nondominated_rank(np.column_stack([metrics[k] for k in goal]), feasible)
    psi = np.asarray(psi_score(metrics[goal[0]], metrics["dtl_rms"], passive[goal[0]],
                               passive["dtl_rms"]))
    chosen = choose(psi, rank, constraints)
    nevals = sum(len(h[2]) for h in history)
    return TuneResult(
        space=space, config=config, vehicle=vehicle, seed=int(seed), pop=pop, gens=gens,
        road_seeds=road_seeds, passive=passive, bounds=bounds, params=real, metrics=metrics,
        constraints=constraints, feasible=feasible, rank=rank, psi=psi, chosen=chosen,
        history_params=np.concatenate([h[2] for h in history]),
        history_metrics={k: np.concatenate([h[3][k] for h in history]) for k in REPORTED},
        history_generation=np.concatenate([np.full(len(h[2]), h[0]) for h in history]),
        wall_seconds=wall, sim_steps=(nevals + 1) * roads * config.nsteps, workers=workers,
        comfort=comfort, engine=engine,
    )


def _lookup(history, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(parameters (n, nparam), metrics) of the search points ``x`` from the evaluation history."""
    allx = np.ascontiguousarray(np.concatenate([h[1] for h in history]))
    allp = np.concatenate([h[2] for h in history])
    allm = {k: np.concatenate([h[3][k] for h in history]) for k in REPORTED}
    index = {row.tobytes(): i for i, row in enumerate(allx)}
    rows = [index[row.tobytes()] for row in np.ascontiguousarray(x, dtype=float)]
    return allp[rows], {k: v[rows] for k, v in allm.items()}


# -- figure -----------------------------------------------------------------------------------------
def plot_front(result: TuneResult, path: str | Path) -> Path:
    """Paper Figs 19-20: the Pareto front in (sigma_BA, sigma_DTL) and psi along it, P marked.

    Every evaluation is drawn, the infeasible ones (a constraint violated) apart from the feasible
    ones, and the axes hold them all; the title gives population, generations and counts.
    """
    front = result.front_order()
    m = result.metrics
    key = result.objectives[0]
    chosen = int(np.flatnonzero(front == result.chosen)[0]) if result.rank[result.chosen] == 0 else None
    hm = result.history_metrics
    feasible = np.all(np.column_stack([hm[k] / result.bounds[k] - 1.0 for k in result.constraint_keys]) <= 0.0, axis=1)
    title = (f"{result.space.controller}, pop {result.pop} x {result.gens} gens: {len(feasible)} evaluated, "
             f"{int(feasible.sum())} feasible")
    if not len(front):
        title += "; NO feasible solution"
    return plot_front_arrays(
        path, m[key][front], m["dtl_rms"][front], result.psi[front], chosen,
        {"sma_rms": result.passive[key], "dtl_rms": result.passive["dtl_rms"]},
        title=title, evaluated=(hm[key], hm["dtl_rms"]), evaluated_feasible=feasible,
        sma_bound=result.bounds[key], dtl_bound=result.bounds["dtl_rms"],
        sma_label="sigma_BA,w, Wk-weighted SMA RMS [m/s^2]" if result.comfort == "wk" else None)


def plot_front_arrays(path: str | Path, sma: np.ndarray, dtl: np.ndarray, psi: np.ndarray,
                      chosen: int | None, passive: Mapping[str, float], *, title: str,
                      evaluated: tuple[np.ndarray, np.ndarray] | None = None,
                      evaluated_feasible: np.ndarray | None = None,
                      sma_bound: float | None = None, dtl_bound: float | None = None,
                      sma_label: str | None = None) -> Path:
    """Figs 19-20 from the front's (k,) arrays sorted by sigma_BA; ``chosen`` indexes them.

    ``evaluated``: (sigma_BA, sigma_DTL) of every evaluation, (n,) each; ``evaluated_feasible``
    (n,) bool marks which met the constraints (the others are drawn as red crosses).
    ``sma_bound``, ``dtl_bound``: the constraint bounds, dotted. The axes fit every point and bound.
    ``sma_label``: the x-axis label (default: the unweighted SMA RMS).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sma, dtl, psi = (np.asarray(a, dtype=float) for a in (sma, dtl, psi))
    fig, (ax_f, ax_p) = plt.subplots(1, 2, figsize=(11, 5.0), constrained_layout=True)
    xs, ys = [sma, [passive["sma_rms"]]], [dtl, [passive["dtl_rms"]]]
    if evaluated is not None:
        ex, ey = (np.asarray(a, dtype=float) for a in evaluated)
        ok = np.ones(len(ex), bool) if evaluated_feasible is None else np.asarray(evaluated_feasible, bool)
        ax_f.scatter(ex[ok], ey[ok], s=8, c="0.6",
                     label="evaluated" if evaluated_feasible is None else f"evaluated, feasible ({ok.sum()})")
        if (~ok).any():
            ax_f.scatter(ex[~ok], ey[~ok], s=18, marker="x", c="tab:red", lw=0.8, alpha=0.7,
                         label=f"evaluated, infeasible ({(~ok).sum()}: over the SMA, DTL or SWS-peak bound)")
        xs.append(ex)
        ys.append(ey)
    ax_f.plot(sma, dtl, "o-", ms=4, color="tab:blue", label=f"Pareto front ({len(sma)})")
    if chosen is not None:
        ax_f.plot(sma[chosen], dtl[chosen], "*", ms=16, color="gold", mec="k", label="P (best psi)")
    ax_f.plot(passive["sma_rms"], passive["dtl_rms"], "kx", ms=10, mew=2, label="passive")
    if sma_bound is not None:
        ax_f.axvline(sma_bound, color="k", lw=0.8, ls=":", label="constraint bounds")
        xs.append([sma_bound])
    if dtl_bound is not None:
        ax_f.axhline(dtl_bound, color="k", lw=0.8, ls=":",
                     label=None if sma_bound is not None else "constraint bounds")
        ys.append([dtl_bound])
    x_all, y_all = np.concatenate(xs), np.concatenate(ys)
    x_all, y_all = x_all[np.isfinite(x_all)], y_all[np.isfinite(y_all)]
    if len(x_all) and len(y_all):  # every point inside the axes, with a margin
        px = 0.06 * np.ptp(x_all) + 1e-3 * max(abs(x_all).max(), 1e-3)
        py = 0.06 * np.ptp(y_all) + 1e-3 * max(abs(y_all).max(), 1.0)
        ax_f.set_xlim(x_all.min() - px, x_all.max() + px)
        ax_f.set_ylim(y_all.min() - py, y_all.max() + py)
    ax_f.set(xlabel=sma_label or "sigma_BA, SMA RMS [m/s^2]", ylabel="sigma_DTL, DTL RMS [N]")
    ax_f.set_title(f"Pareto front ({title})", fontsize=10)
    ax_f.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)  # below: no point hidden
    ax_p.plot(np.arange(1, len(psi) + 1), psi, "o-", ms=4, color="tab:blue")
    if chosen is not None:
        ax_p.plot(chosen + 1, psi[chosen], "*", ms=16, color="gold", mec="k", label=f"P: psi = {psi[chosen]:.4f}")
        ax_p.legend(fontsize=8)
    ax_p.xaxis.get_major_locator().set_params(integer=True)
    ax_p.set_xlim(0.5, max(len(psi), 1) + 0.5)
    ax_p.set(xlabel="Pareto solution (by increasing sigma_BA)", ylabel="psi")
    ax_p.set_title("score psi = 0.65 dBA/BA_p + 0.35 dDTL/DTL_p", fontsize=10)
    for ax in (ax_f, ax_p):
        ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
