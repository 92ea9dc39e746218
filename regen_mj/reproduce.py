"""The paper's section 5 study, regenerated: `regen-mj reproduce [--quick] --out DIR`.

Class C road (ISO intensity), 20 m/s, the paper's car and ELEMRD as printed (the shipped vehicle
``paper``): the passive damper, LQR with the paper's weights (both readings of which weight goes
with which state, section 8 of issue 10), LQR with our tuned weights, PID (tuned) and skyhook,
every row on the same road seeds. Every row then runs again on the ``default`` vehicle (the same
car with realistic damper dynamics, bump stops and its generator), giving a sensitivity table.
Writes DIR/report.md (our numbers beside Table 8 and section 5.2, with the differences, paired
standard errors and the paper's qualitative claims checked), DIR/table8.json and the figures of
Figs 11-13 and 19-25.

Tuned weights come from regen_mj.controllers/presets/{lqr,pid}-tuned.toml (made once by `regen-mj tune`,
their [metadata] says how) unless ``retune`` is asked or a preset is missing; ``quick`` always
runs a tiny tuning so that the whole path runs in the test suite. The paper's numbers are the
packaged ``regen_mj/data/wei2025.toml`` (`regen_mj.reference.load_reference`), or a file given
with ``reference``, validated before anything runs.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .analysis import feedback_stationary_rms, stationary_rms
from .control import make_controller
from .metrics import psi as psi_score, welch_psd
from .params import ParameterError, VehicleParams, elemrd_params_for_load, load_vehicle
from .reference import load_reference, packaged_path
from .engine import run_batch
from .road import RoadSpec
from .rollout import RunConfig
from .serialize import jsonable

ROWS = ("passive", "lqr", "lqr_prose", "lqr_tuned", "pid", "skyhook")
LABELS = {"passive": "passive 1500 N s/m", "lqr": "LQR, paper weights (as its cost formula assigns them)",
          "lqr_prose": "LQR, paper weights as its prose assigns them (q2 and q3 swapped)",
          "lqr_tuned": "LQR, our tuned weights", "pid": "PID, our tuned gains",
          "skyhook": "skyhook (default c_sky)"}
SHORT = {"passive": "passive", "lqr": "LQR (paper q, formula)", "lqr_prose": "LQR (paper q, prose)",
         "lqr_tuned": "LQR tuned", "pid": "PID", "skyhook": "skyhook"}
COLOURS = {"passive": "k", "lqr": "tab:blue", "lqr_prose": "tab:purple", "lqr_tuned": "tab:cyan",
           "pid": "tab:red", "skyhook": "tab:green"}
KEPT = ("body_acceleration", "dynamic_tire_load", "suspension_deflection", "power_generated", "force_mr", "force_em")
VEHICLES = ("paper", "default")  # Table 8 on the first, the sensitivity table on the second
# The paper row each of ours is compared with (None: the paper has no such controller).
COUNTERPART = {"passive": "passive", "lqr": "lqr", "lqr_prose": "lqr", "lqr_tuned": "lqr", "pid": "pid",
               "skyhook": None}


@dataclass(frozen=True)
class Settings:
    """How big the study is. Full: several minutes without re-tuning on 2 busy cores."""

    seeds: int = 8  # road realisations per row (table: pooled RMS, s.e. across seeds)
    duration: float = 65.0  # [s] per realisation, incl. warmup
    warmup: float = 5.0  # [s]
    ra_values: tuple[float, ...] = (2.0, 5.0, 11.5, 23.0, 46.0, 115.0)  # Fig 25 sweep [ohm]
    ra_seeds: int = 4
    tune_pop: int = 64  # paper size, for --tune or a missing preset
    tune_gens: int = 50
    tune_duration: float = 30.0
    window: float = 10.0  # [s] shown in the time-history figures


QUICK = Settings(seeds=2, duration=8.0, warmup=2.0, ra_values=(2.0, 11.5, 46.0), ra_seeds=1,
                 tune_pop=8, tune_gens=2, tune_duration=4.0, window=4.0)


def preset_path(name: str) -> Path:
    return Path(str(resources.files("regen_mj.controllers").joinpath("presets", f"{name}-tuned.toml")))


def _pool(key: str, values: np.ndarray) -> float:
    """One metric over roads: RMS keys as the root of the mean square (one long realisation cut into
    pieces), everything else (means, peaks, time fractions) as the mean over the roads."""
    v = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(v**2))) if key.endswith("_rms") else float(np.mean(v))


def _pooled(values: Mapping[str, np.ndarray]) -> tuple[dict[str, float], dict[str, float]]:
    """Per-seed metrics (nseeds,) -> (pooled value, standard error across seeds) per key.

    Every key of ``values`` (the metrics of `run_batch`, whatever the rollout reports) pools by
    `_pool`; peaks are thus the mean of the per-seed peaks (what one realisation of this length
    shows).
    """
    out, se = {}, {}
    for key, v in values.items():
        v = np.asarray(v, dtype=float)
        out[key] = _pool(key, v)
        se[key] = float(np.std(v, ddof=1) / math.sqrt(len(v))) if len(v) > 1 else float("nan")
    return out, se


def _jackknife(statistic: Callable[[np.ndarray], float], n: int) -> float:
    """Standard error of ``statistic(keep)`` (keep: bool mask over n roads) by leave-one-road-out.

    Used for statistics of two rows on the same roads (a change vs passive, psi), so the error is
    the paired one: the road-to-road scatter common to both rows cancels. NaN for n < 2.
    """
    if n < 2:
        return float("nan")
    values = []
    for i in range(n):
        keep = np.ones(n, dtype=bool)
        keep[i] = False
        values.append(statistic(keep))
    values = np.asarray(values)
    return float(math.sqrt((n - 1) / n * np.sum((values - values.mean()) ** 2)))


def _change(row: Mapping[str, np.ndarray], base: Mapping[str, np.ndarray], key: str) -> tuple[float, float]:
    """(pooled row / pooled base - 1, paired jackknife standard error) of metric ``key``; the two
    dicts hold per-road values on the same roads."""
    a, b = np.asarray(row[key], dtype=float), np.asarray(base[key], dtype=float)

    def ratio(keep: np.ndarray) -> float:
        den = _pool(key, b[keep])
        return _pool(key, a[keep]) / den - 1.0 if den else float("nan")

    return ratio(np.ones(len(a), dtype=bool)), _jackknife(ratio, len(a))


def _psi(row: Mapping[str, np.ndarray], passive: Mapping[str, np.ndarray]) -> tuple[float, float]:
    """(psi of the pooled row against the pooled passive row, paired jackknife standard error)."""
    def value(keep: np.ndarray) -> float:
        return float(psi_score(_pool("sma_rms", row["sma_rms"][keep]), _pool("dtl_rms", row["dtl_rms"][keep]),
                               _pool("sma_rms", passive["sma_rms"][keep]), _pool("dtl_rms", passive["dtl_rms"][keep])))

    n = len(row["sma_rms"])
    return value(np.ones(n, dtype=bool)), _jackknife(value, n)


def _band(f: np.ndarray, p: np.ndarray, lo: float, hi: float) -> float:
    """Integral of a PSD over [lo, hi] Hz (trapezoid on the Welch grid)."""
    keep = (f >= lo) & (f <= hi)
    return float(np.trapezoid(p[keep], f[keep]))


def exact_lqr(car, road: RoadSpec, speed: float, weights: Mapping[str, float]) -> dict[str, dict[str, float]]:
    """The UNCLIPPED LQR on the paper's own linear model, exactly (Lyapunov), for both readings.

    ``weights`` are the paper's printed q1, q2, q3. "formula": its cost J = int q1 zs''^2 +
    q2 (zs - zt)^2 + q3 (zt - zr)^2; "prose": its text, which calls q2 the tire-deflection and q3
    the working-space weight (q2 and q3 swapped). Returns reading -> {sma_rms, dtl_rms, sws_rms}
    and "passive" (the paper's 1500 N s/m damper on the same linear car and road).
    """
    from regen_mj.controllers.lqr import lqr_gain

    out = {}
    passive = stationary_rms(car, car.passive_damping, road, speed)
    out["passive"] = {k: getattr(passive, k) for k in ("sma_rms", "dtl_rms", "sws_rms")}
    for reading, (q2, q3) in (("formula", ("q2", "q3")), ("prose", ("q3", "q2"))):
        gain = lqr_gain(car, weights["q1"], weights[q2], weights[q3])[0]
        lqr = feedback_stationary_rms(car, gain, road, speed)
        out[reading] = {k: getattr(lqr, k) for k in ("sma_rms", "dtl_rms", "sws_rms")}
        out[reading].update(q_sws=float(weights[q2]), q_tire=float(weights[q3]))
    return out


class _Study:
    def __init__(self, out: Path, settings: Settings, seed: int, nthread: int, progress: bool | None,
                 tunes: bool = False):
        self.out, self.s, self.nthread, self.progress = out, settings, nthread, progress
        self._tunes = tunes
        self.vehicles = {name: load_vehicle(name) for name in VEHICLES}
        self.vehicle = self.vehicles["paper"]
        self.config = RunConfig(speed=20.0, duration=settings.duration, warmup=settings.warmup, seed=seed,
                                road=RoadSpec(road_class="C"))
        self.seeds = [seed + k for k in range(settings.seeds)]
        # vehicle name -> row -> metric -> value / standard error / per-road values (nseeds,)
        self.results: dict[str, dict[str, dict[str, float]]] = {}
        self.errors: dict[str, dict[str, dict[str, float]]] = {}
        self.per_road: dict[str, dict[str, dict[str, np.ndarray]]] = {}
        self.logs: dict[str, dict[str, np.ndarray]] = {}
        self.psd: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}
        self.controllers: dict[str, dict[str, Any]] = {}
        self.tuning: dict[str, dict[str, Any]] = {}
        self.files: list[Path] = []
        from .progress import Progress

        # Work counted in batch-seconds simulated (a batch costs about the same whatever its size
        # on 2 cores: measured 42-98 s a row of 8 roads, 72-78 s a sweep point of 4); figures as a row.
        self._bar = Progress("reproduce", self.total_work(), unit="batch-s", enabled=progress)
        self._pending = 0.0

    @property
    def rows(self) -> dict[str, dict[str, float]]:
        """Table 8 on the paper vehicle: row -> metric -> pooled value."""
        return self.results["paper"]

    @property
    def stderr(self) -> dict[str, dict[str, float]]:
        return self.errors["paper"]

    # -- steps --------------------------------------------------------------------------------------
    def total_work(self) -> int:
        s = self.s
        tuning = 0.0 if not self._tunes else 2 * (s.tune_gens + 1) * s.tune_duration
        return round(tuning + (len(VEHICLES) * len(ROWS) + 1 + len(s.ra_values)) * s.duration)

    def say(self, text: str, work: float = 0.0) -> None:
        """Progress: the previous stage is done, ``text`` starts (``work`` batch-s of it)."""
        self._bar.update(round(self._pending), label=text)
        self._pending = work

    def finish(self) -> None:
        self._bar.update(round(self._pending), label="done")
        self._pending = 0.0
        self._bar.close()

    def tuned(self, name: str, retune: bool, quick: bool) -> dict[str, float]:
        """Weights of ``name`` ("lqr" or "pid"): the preset, or a fresh tuning written to DIR/tune_NAME."""
        from regen_mj.controllers.weights import read_weights

        from .tune import tune

        path = preset_path(name)
        if not (retune or quick) and path.is_file():
            controller, params = read_weights(path)
            meta = tomllib.loads(path.read_text()).get("metadata", {})
            self.tuning[name] = {"source": f"preset controllers/presets/{path.name}", "metadata": meta}
            return {k: float(v) for k, v in params.items()}
        s = self.s
        self.say(f"tuning {name}: NSGA-II pop {s.tune_pop} x {s.tune_gens} gens, {s.tune_duration:g} s road",
                 (s.tune_gens + 1) * s.tune_duration)
        config = replace(self.config, duration=s.tune_duration, warmup=min(s.warmup, s.tune_duration / 2))
        result = tune(name, config, self.vehicle, pop=s.tune_pop, gens=s.tune_gens, seed=self.config.seed,
                      nthread=self.nthread, progress=self.progress)
        folder = self.out / f"tune_{name}"
        self.files += result.write(folder, plot=False, metadata={"command": "regen-mj reproduce",
                                                                 "vehicle": "paper"})
        meta = tomllib.loads((folder / "weights.toml").read_text())["metadata"]
        self.tuning[name] = {"source": f"tuned in this run ({folder.name}/)", "metadata": meta,
                             "wall_seconds": result.wall_seconds}
        return result.chosen_params

    def controller(self, row: str, vehicle: VehicleParams, weights: Mapping[str, Mapping[str, float]]):
        if row == "passive":
            return make_controller("passive", damping=vehicle.car.passive_damping)
        if row == "lqr":
            return make_controller("lqr-paper", vehicle=vehicle)
        if row == "lqr_prose":
            from regen_mj.controllers.lqr import paper_weights

            q = paper_weights()
            return make_controller("lqr", vehicle=vehicle, q1=q["q1"], q2=q["q3"], q3=q["q2"])
        if row == "lqr_tuned":
            return make_controller("lqr", vehicle=vehicle, **weights["lqr"])
        if row == "pid":
            return make_controller("pid", vehicle=vehicle, **weights["pid"])
        if row == "skyhook":
            return make_controller("skyhook", vehicle=vehicle)
        raise ParameterError(f"row {row!r}")

    def simulate_rows(self, weights: Mapping[str, Mapping[str, float]], vehicle_name: str = "paper") -> None:
        """Every row on ``vehicle_name``'s vehicle, the same roads; the paper vehicle's runs are
        recorded (figures, PSDs, velocity RMS), the others give metrics only."""
        vehicle = self.vehicles[vehicle_name]
        record = vehicle_name == "paper"
        dt = self.config.dt
        first = int(math.ceil(self.config.warmup / dt - 1e-9))
        results, errors, per_road = {}, {}, {}
        for row in ROWS:
            self.say(f"{row} on the {vehicle_name} vehicle: {len(self.seeds)} roads x {self.config.duration:g} s",
                     self.config.duration)
            controller = self.controller(row, vehicle, weights)
            if record:
                self.controllers[row] = controller.describe()
            result = run_batch(controller, self.config, vehicle, seeds=self.seeds, record=record,
                               nthread=self.nthread)
            per_road[row] = {k: np.asarray(v, dtype=float) for k, v in result.metrics.items()}
            if record:
                log = result.log
                # RMS suspension velocity per road, for the check P_rms ~ sqrt(3) F_e,rms v_rms.
                per_road[row]["velocity_rms"] = np.sqrt(np.mean(log["suspension_velocity"][first:] ** 2, axis=0))
                self.logs[row] = {k: np.array(log[k][:, 0]) for k in KEPT}
                self.logs[row]["time"] = result.time
                # Welch PSDs after the warm-up, averaged over the seeds (each seed its own estimate).
                self.psd[row] = {}
                for key in ("body_acceleration", "dynamic_tire_load", "suspension_deflection"):
                    estimates = [welch_psd(log[key][first:, k], dt) for k in range(len(self.seeds))]
                    self.psd[row][key] = (estimates[0][0], np.mean([p for _, p in estimates], axis=0))
                del log
            del result
            results[row], errors[row] = _pooled(per_road[row])
        for row in ROWS:
            results[row]["psi"], errors[row]["psi"] = _psi(per_road[row], per_road["passive"])
        self.results[vehicle_name], self.errors[vehicle_name], self.per_road[vehicle_name] = results, errors, per_road

    def change(self, row: str, key: str, vehicle_name: str = "paper") -> tuple[float, float]:
        """Change of ``key`` vs the passive row on the same vehicle and roads, and its paired s.e."""
        runs = self.per_road[vehicle_name]
        return _change(runs[row], runs["passive"], key)

    def over_limit(self, row: str, vehicle_name: str = "paper") -> int:
        """How many roads take ``row`` beyond the stroke limit (max |zs - zt| > car.stroke_limit)."""
        limit = self.vehicles[vehicle_name].car.stroke_limit
        return int(np.sum(self.per_road[vehicle_name][row]["sws_peak"] > limit))

    def ra_sweep(self, weights) -> dict[str, Any]:
        """Fig 25: the LQR (paper weights) with other external loads Ra; same roads."""
        config = self.config
        seeds = self.seeds[: self.s.ra_seeds]
        sweep: dict[str, list[float]] = {k: [] for k in ("sma_rms", "dtl_rms", "force_mr_rms", "force_em_rms",
                                                          "power_generated_mean", "power_load_mean")}
        for ra in self.s.ra_values:
            self.say(f"Ra sweep: {ra:g} ohm", self.config.duration)
            vehicle = VehicleParams(car=self.vehicle.car, elemrd=elemrd_params_for_load(ra, self.vehicle.elemrd))
            result = run_batch(self.controller("lqr", vehicle, weights), config, vehicle, seeds=seeds,
                               nthread=self.nthread)
            pooled, _ = _pooled(result.metrics)
            for key in sweep:
                sweep[key].append(pooled[key])
        return {"ra": list(self.s.ra_values), "seeds": seeds, **sweep}


# -- figures ------------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _window(study: _Study) -> np.ndarray:
    t = study.logs["passive"]["time"]
    start = study.config.warmup
    return (t >= start) & (t < start + study.s.window)


def fig_time_histories(study: _Study, path: Path) -> Path:
    plt = _plt()
    keep = _window(study)
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True, constrained_layout=True)
    specs = (("body_acceleration", "SMA [m/s^2]", 1.0), ("dynamic_tire_load", "DTL [N]", 1.0),
             ("suspension_deflection", "SWS [mm]", 1e3))
    for ax, (key, label, scale) in zip(axes, specs):
        for row in ("passive", "lqr", "pid"):
            log = study.logs[row]
            ax.plot(log["time"][keep], scale * log[key][keep], color=COLOURS[row], lw=0.8, label=LABELS[row])
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"Fig 21: class C, 20 m/s, road seed {study.seeds[0]}")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_psd(study: _Study, path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2), constrained_layout=True)
    specs = (("body_acceleration", "SMA PSD [(m/s^2)^2/Hz]", (1.0, 3.0)),
             ("dynamic_tire_load", "DTL PSD [N^2/Hz]", (8.0, 15.0)),
             ("suspension_deflection", "SWS PSD [m^2/Hz]", (0.5, 3.0)))
    for ax, (key, label, band) in zip(axes, specs):
        for row in ROWS:
            f, p = study.psd[row][key]
            keep = (f >= 0.3) & (f <= 30)
            ax.loglog(f[keep], p[keep], color=COLOURS[row], lw=1.0, label=SHORT[row])
        ax.axvspan(*band, color="0.9", zorder=0)
        ax.set(xlabel="frequency [Hz]", ylabel=label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Fig 22: Welch PSDs, mean over {len(study.seeds)} roads (shaded: the paper's bands)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _trace_stats(values: np.ndarray) -> tuple[float, float]:
    """(RMS, max |value|) of the trace as drawn."""
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values**2))), float(np.max(np.abs(values)))


def fig_power(study: _Study, path: Path) -> Path:
    """Fig 23: the generated power e i of one road over the window; the legend gives the RMS and
    peak of the trace drawn (the pooled values over all roads are in the report)."""
    plt = _plt()
    keep = _window(study)
    fig, ax = plt.subplots(figsize=(10, 3.8), constrained_layout=True)
    for row in ("pid", "lqr"):
        log = study.logs[row]
        rms, peak = _trace_stats(log["power_generated"][keep])
        ax.plot(log["time"][keep], log["power_generated"][keep], color=COLOURS[row], lw=0.8,
                label=f"{LABELS[row]}: this trace RMS {rms:.1f} W, peak {peak:.0f} W")
    ax.set(xlabel="time [s]", ylabel="generated power e i [W]",
           title=f"Fig 23: generator's total electrical power e i = i^2 (Ra + R0), Ra = R0 = 11.5 ohm; "
                 f"road seed {study.seeds[0]}, {study.s.window:g} s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_forces(study: _Study, path: Path) -> Path:
    """Fig 24: F_a and F_e of the LQR (paper weights) on one road; the legend gives the trace's RMS."""
    plt = _plt()
    keep = _window(study)
    log = study.logs["lqr"]
    fig, ax = plt.subplots(figsize=(10, 3.8), constrained_layout=True)
    for key, label in (("force_mr", "F_a (MR adjustable)"), ("force_em", "F_e (electromagnetic)")):
        rms, _ = _trace_stats(log[key][keep])
        ax.plot(log["time"][keep], log[key][keep], lw=0.8, label=f"{label}: this trace RMS {rms:.1f} N")
    ax.set(xlabel="time [s]", ylabel="force [N]",
           title=f"Fig 24: ELEMRD forces, LQR with the paper's weights; road seed {study.seeds[0]}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_ra(sweep: Mapping[str, Any], path: Path) -> Path:
    plt = _plt()
    fig, (ax_f, ax_v) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    ra = sweep["ra"]
    ax_f.semilogx(ra, sweep["force_mr_rms"], "o-", label="F_a RMS")
    ax_f.semilogx(ra, sweep["force_em_rms"], "s-", label="F_e RMS")
    ax_f.set(xlabel="load resistance Ra [ohm]", ylabel="force RMS [N]", title="Fig 25a: damper forces")
    ax_f.legend()
    ax_v.semilogx(ra, sweep["sma_rms"], "o-", color="tab:purple")
    ax_v.set(xlabel="load resistance Ra [ohm]", ylabel="SMA RMS [m/s^2]", title="Fig 25b: vibration")
    ax_v.tick_params(axis="y", colors="tab:purple")
    twin = ax_v.twinx()
    twin.semilogx(ra, sweep["dtl_rms"], "s-", color="tab:orange")
    twin.set_ylabel("DTL RMS [N]")
    twin.tick_params(axis="y", colors="tab:orange")
    for ax in (ax_f, ax_v):
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(11.5, color="k", lw=0.8, ls=":")
    fig.suptitle("LQR (paper weights), class C, 20 m/s; dotted: Ra = R0")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig_bench(vehicle: VehicleParams, out: Path) -> tuple[list[Path], dict[str, Any]]:
    """Figs 11-13: damping loops at 8.3 Hz / 10 mm, peak forces vs the prototype, EMF at 5 Hz."""
    from .rig import plot_loops, run_rig

    plt = _plt()
    bench = vehicle.elemrd.bench
    open_circuit = elemrd_params_for_load("open", vehicle.elemrd)
    loops = [run_rig(open_circuit, current=i, frequency=bench.damping_frequency, amplitude=bench.damping_amplitude)
             for i in bench.damping_current]
    p11 = out / "fig11_bench_loops.png"
    plot_loops(loops, str(p11))
    emf = [run_rig(open_circuit, current=0.0, frequency=bench.emf_frequency, amplitude=a) for a in bench.emf_amplitude]
    fig, (ax_b, ax_e) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    x = np.arange(len(loops))
    ax_b.bar(x - 0.2, [r.force_peak for r, _ in loops], 0.4, label="model (QC/T 491 read-out)")
    ax_b.bar(x + 0.2, bench.damping_peak_force, 0.4, label="prototype (paper)")
    ax_b.set_xticks(x, [f"{i:g} A" for i in bench.damping_current])
    ax_b.set(ylabel="peak damping force [N]", title="Fig 12: peak force, 8.3 Hz, 10 mm")
    ax_b.legend(fontsize=8)
    for (r, c), target in zip(emf, bench.emf_rms):
        ax_e.plot(c.time * 1e3, c.emf, label=f"{r.amplitude * 1e3:g} mm: RMS {r.emf_rms:.1f} V (paper {target} V)")
    ax_e.set(xlabel="time [ms]", ylabel="EMF [V]", title=f"Fig 13: open-circuit EMF, {bench.emf_frequency:g} Hz")
    ax_e.legend(fontsize=8)
    for ax in (ax_b, ax_e):
        ax.grid(True, alpha=0.3)
    p12 = out / "fig12_13_bench.png"
    fig.savefig(p12, dpi=110)
    plt.close(fig)
    data = {"peak_force": [r.force_peak for r, _ in loops], "emf_rms": [r.emf_rms for r, _ in emf]}
    return [p11, p12], data


def _front_figure(study: _Study, name: str, path: Path) -> Path | None:
    """Figs 19-20 from the tuning's front (fresh run or the preset's [metadata])."""
    from .tune import plot_front_arrays

    meta = study.tuning.get(name, {}).get("metadata", {})
    if "front_sma_rms" not in meta:
        return None
    sma, dtl, psi = meta["front_sma_rms"], meta["front_dtl_rms"], meta["front_psi"]
    chosen = int(np.argmax(psi)) if len(psi) else None
    passive = {"sma_rms": meta["passive_sma_rms"], "dtl_rms": meta["passive_dtl_rms"]}
    return plot_front_arrays(path, sma, dtl, psi, chosen, passive,
                             title=f"{name}, pop {meta.get('pop')}, {meta.get('gens')} gens, "
                                   f"{meta.get('duration')} s road, seed {meta.get('seed')}",
                             sma_bound=passive["sma_rms"])


# -- the report -------------------------------------------------------------------------------------
def _pct(ours: float, theirs: float) -> str:
    if theirs is None or not math.isfinite(theirs) or theirs == 0:
        return "n/a"
    return f"{(ours / theirs - 1) * 100:+.1f} %"


def _pct_se(change: tuple[float, float]) -> str:
    """"+x.x +- y.y %" from (relative change, its standard error)."""
    value, err = change
    if not math.isfinite(value):
        return "n/a"
    return f"{100 * value:+.1f}" + (f" +- {100 * err:.1f}" if math.isfinite(err) else "") + " %"


def _paper_numbers(ref: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """Paper rows -> metric -> value (Table 8 and section 5.2)."""
    t8 = ref["table8"]
    out = {row: dict(zip(t8["columns"], t8[row])) for row in ("passive", "lqr", "pid")}
    reg = ref["regeneration"]
    out["lqr"].update(power_generated_rms=reg["lqr_power_rms"], power_generated_peak=reg["lqr_power_peak"],
                      force_mr_rms=reg["lqr_force_mr_rms"], force_em_rms=reg["lqr_force_em_rms"])
    out["pid"].update(power_generated_rms=reg["pid_power_rms"], power_generated_peak=reg["pid_power_peak"])
    return out


def _flat(value: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dataclass dict -> {"car.bump_stop": ..., ...} (a generator table stays one entry)."""
    if isinstance(value, dict) and not {"positions", "back_emf"} <= set(value):
        out = {}
        for key, item in value.items():
            out.update(_flat(item, f"{prefix}{key}."))
        return out
    return {prefix[:-1]: value}


def vehicle_differences(base: VehicleParams, other: VehicleParams) -> list[str]:
    """Every parameter in which ``other`` differs from ``base``, as "name: base -> other"."""
    a, b = _flat(dataclasses.asdict(base)), _flat(dataclasses.asdict(other))

    def show(value: Any) -> str:
        if isinstance(value, dict):  # a generator table; its source by file name (not where installed)
            source = Path(value.get("source") or "").name or "no source given"
            return f"table ({len(value['positions'])} points, {source})"
        return repr(value)

    return [f"`{key}`: {show(a.get(key))} -> {show(b.get(key))}" for key in sorted(set(a) | set(b))
            if a.get(key) != b.get(key)]


def claims(study: _Study, sweep: Mapping[str, Any]) -> list[dict[str, Any]]:
    """The paper's qualitative claims (section 5.2) checked on our numbers."""
    r = study.rows
    out = []

    def add(claim: str, holds: bool, evidence: str) -> None:
        out.append({"claim": claim, "holds": bool(holds), "evidence": evidence})

    p = r["passive"]

    def change(row: str, key: str) -> str:
        return _pct_se(study.change(row, key))

    add("both controllers lower SMA vs passive",
        r["lqr"]["sma_rms"] < p["sma_rms"] and r["pid"]["sma_rms"] < p["sma_rms"],
        f"SMA RMS passive {p['sma_rms']:.3f}, LQR (paper q) {r['lqr']['sma_rms']:.3f} "
        f"({change('lqr', 'sma_rms')}), LQR tuned {r['lqr_tuned']['sma_rms']:.3f} "
        f"({change('lqr_tuned', 'sma_rms')}), PID {r['pid']['sma_rms']:.3f} "
        f"({change('pid', 'sma_rms')}) m/s^2 (+- paired s.e. over the roads)")
    d = {k: r[k]["dtl_rms"] - p["dtl_rms"] for k in ("lqr", "lqr_tuned", "pid")}
    add("PID raises DTL more than LQR", d["pid"] > d["lqr"] and d["pid"] > d["lqr_tuned"],
        f"DTL RMS change vs passive: PID {change('pid', 'dtl_rms')}, LQR (paper q) "
        f"{change('lqr', 'dtl_rms')}, LQR tuned {change('lqr_tuned', 'dtl_rms')} (+- paired s.e.)")

    def band(row, key, lo, hi):
        f, psd = study.psd[row][key]
        return _band(f, psd, lo, hi)

    b = {row: band(row, "body_acceleration", 1.0, 3.0) for row in ROWS}
    sma_band = "SMA power in 1-3 Hz [(m/s^2)^2]: " + ", ".join(f"{row} {b[row]:.4f}" for row in ROWS)
    add("semi-active lowers the SMA PSD in 1-3 Hz", b["lqr"] < b["passive"] and b["pid"] < b["passive"],
        sma_band)
    add("PID lowers the 1-3 Hz SMA PSD the most", b["pid"] <= min(b["lqr"], b["lqr_tuned"]), sma_band)
    h = {row: band(row, "dynamic_tire_load", 8.0, 15.0) for row in ROWS}
    add("PID has higher DTL PSD in 8-15 Hz", h["pid"] > h["passive"] and h["pid"] > h["lqr"],
        "DTL power in 8-15 Hz [N^2]: " + ", ".join(f"{row} {h[row]:.0f}" for row in ROWS))
    w = {row: band(row, "suspension_deflection", 0.5, 3.0) for row in ROWS}
    add("semi-active lowers the SWS PSD in 0.5-3 Hz", w["lqr"] < w["passive"] and w["pid"] < w["passive"],
        "SWS power in 0.5-3 Hz [mm^2]: " + ", ".join(f"{row} {w[row] * 1e6:.2f}" for row in ROWS))
    fa = np.asarray(sweep["force_mr_rms"])
    sma, dtl = np.asarray(sweep["sma_rms"]), np.asarray(sweep["dtl_rms"])
    spread = max(np.ptp(sma) / sma.mean(), np.ptp(dtl) / dtl.mean())
    fa_change = np.ptp(fa) / fa.mean()
    monotone = bool(np.all(np.diff(fa) > 0))
    add("smaller Ra lowers F_a, vibration metrics change little",
        monotone and spread < 0.05 and spread < fa_change,
        f"over Ra = {sweep['ra'][0]:g}-{sweep['ra'][-1]:g} ohm: F_a RMS {fa[0]:.1f} -> {fa[-1]:.1f} N "
        f"({'rising' if monotone else 'not monotone'} with Ra, spread {fa_change:.0%}); SMA and DTL RMS "
        f"spread {spread:.1%} (criterion: F_a rises with Ra, vibration spread < 5 % and < F_a's)")
    return out


def _ratio(study: _Study, key: str) -> str:
    q = study.controllers["lqr_tuned"]
    return f"{q[key] / q['q1']:.3g}" if key in q and "q1" in q else "?"


METRICS = (("sma_rms", "SMA RMS [m/s^2]", 1.0, 4), ("dtl_rms", "DTL RMS [N]", 1.0, 1),
           ("sws_rms", "SWS RMS [mm]", 1e3, 2), ("sws_peak", "max SWS [mm] (mean of per-road maxima)", 1e3, 1),
           ("sws_over_limit_fraction", "time beyond the stroke limit [%]", 100.0, 2),
           ("psi", "psi", 1.0, 4), ("power_generated_rms", "generated power e i, RMS [W]", 1.0, 1),
           ("power_generated_peak", "generated power e i, peak [W]", 1.0, 1),
           ("force_mr_rms", "F_a RMS [N]", 1.0, 1), ("force_em_rms", "F_e RMS [N]", 1.0, 1))
NOT_FOR_PASSIVE = ("psi", "power_generated_rms", "power_generated_peak", "force_mr_rms", "force_em_rms")


def _cell(value: float, err: float, scale: float, nd: int) -> str:
    return f"{scale * value:.{nd}f}" + (f" +- {scale * err:.{nd}f}" if math.isfinite(err) else "")


def _stroke_note(study: _Study, row: str, vehicle_name: str) -> str:
    hits = study.over_limit(row, vehicle_name)
    limit = study.vehicles[vehicle_name].car.stroke_limit
    return f" **over {1e3 * limit:g} mm on {hits}/{len(study.seeds)} roads**" if hits else ""


def _table8_lines(study: _Study, paper: Mapping[str, Mapping[str, float]]) -> list[str]:
    r, se = study.rows, study.stderr
    limit = study.vehicle.car.stroke_limit
    lines = ["| row | metric | ours | paper | ours vs paper | ours vs passive (+- paired s.e.) | paper vs passive |",
             "|---|---|---|---|---|---|---|"]
    pp = paper["passive"]
    for row in ROWS:
        counterpart = COUNTERPART[row]
        pr = paper.get(counterpart, {}) if counterpart else {}
        for key, label, scale, nd in METRICS:
            if key not in r[row] or (row == "passive" and key in NOT_FOR_PASSIVE):
                continue
            cell = _cell(r[row][key], se[row].get(key, float("nan")), scale, nd)
            if key == "sws_peak":
                cell += _stroke_note(study, row, "paper")
            theirs = pr.get(key)
            theirs_ok = theirs is not None and math.isfinite(theirs)
            if theirs_ok:
                paper_cell, vs_paper = f"{scale * theirs:.{nd}f}", _pct(r[row][key], theirs)
            elif counterpart is None:
                paper_cell, vs_paper = "not in the paper", ""
            elif key == "sws_peak":
                paper_cell, vs_paper = f"not printed (its tuning bound: {1e3 * limit:g})", ""
            else:
                paper_cell, vs_paper = "not printed", ""
            vs_p = (_pct_se(study.change(row, key)) if row != "passive" and key != "psi" and r["passive"].get(key)
                    else "")
            pvs_p = _pct(theirs, pp[key]) if theirs_ok and key in pp and key != "psi" and row != "passive" else ""
            lines.append(f"| {row} | {label} | {cell} | {paper_cell} | {vs_paper} | {vs_p} | {pvs_p} |")
    return lines


def _readings_lines(study: _Study, exact: Mapping[str, Mapping[str, float]],
                    paper: Mapping[str, Mapping[str, float]]) -> list[str]:
    """Section 8: both readings of the paper's weights, exact (unclipped, linear) and simulated."""
    pp, pl = paper["passive"], paper["lqr"]
    ep = exact["passive"]
    keys = ("sma_rms", "dtl_rms", "sws_rms")
    lines = ["| reading | q on zs - zt (SWS) | q on zt - zr (tire) | model | SMA vs passive | DTL vs passive | "
             "SWS vs passive |", "|---|---|---|---|---|---|---|"]
    for reading, row in (("formula", "lqr"), ("prose", "lqr_prose")):
        e = exact[reading]
        q = f"{e['q_sws']:.4g} | {e['q_tire']:.4g}"
        lines.append(f"| {reading} | {q} | unclipped LQR, the paper's linear model (exact, Lyapunov) | "
                     + " | ".join(_pct(e[k], ep[k]) for k in keys) + " |")
        lines.append(f"| {reading} | {q} | clipped through the ELEMRD, `paper` vehicle (simulated, {len(study.seeds)} "
                     "roads) | " + " | ".join(_pct_se(study.change(row, k)) for k in keys) + " |")
    lines.append("| Table 8 | | | the paper's LQR row | " + " | ".join(_pct(pl[k], pp[k]) for k in keys) + " |")
    f, pr = exact["formula"], exact["prose"]
    sws_f, sma_p = f["sws_rms"] / ep["sws_rms"] - 1, pr["sma_rms"] / ep["sma_rms"] - 1
    paper_sws, paper_sma = pl["sws_rms"] / pp["sws_rms"] - 1, pl["sma_rms"] / pp["sma_rms"] - 1
    text = ("The paper's prose (section 5.1) calls q2 the weight of the dynamic tire deflection and q3 that "
            "of the suspension working space; its cost formula J = int q1 zs''^2 + q2 (zs - zt)^2 + "
            "q3 (zt - zr)^2 dt assigns them the other way round. The `lqr` row uses the formula, `lqr_prose` "
            "the prose. The exact rows put an ideal, unclipped actuator F = -K X on the paper's own linear "
            "quarter car (its state space, Table 7, the same road): the best the printed formulation can do, "
            "which clipping can only approach; percentages do not depend on the road intensity. ")
    if sws_f > 0:
        text += (f"With the weights as the formula assigns them, even the unclipped LQR's SWS RMS is "
                 f"{100 * sws_f:+.1f} % against passive, so Table 8's {100 * paper_sws:+.1f} % is not reachable "
                 "from the printed formulation: it is not a shortcoming of our model. ")
    else:
        text += (f"With the formula's assignment the unclipped LQR's SWS RMS is {100 * sws_f:+.1f} % against "
                 f"passive (Table 8: {100 * paper_sws:+.1f} %). ")
    both = sws_f * paper_sws < 0 and sma_p * paper_sma < 0  # each reading misses one of the paper's signs
    text += (f"The prose's assignment lowers SWS ({_pct(pr['sws_rms'], ep['sws_rms'])}) but moves SMA by "
             f"{100 * sma_p:+.1f} % (Table 8: {100 * paper_sma:+.1f} %)"
             + (", so neither reading gives the signs of both of the paper's changes." if both else "."))
    return lines + ["", text]


def _power_lines(study: _Study, ref: Mapping[str, Any], paper: Mapping[str, Mapping[str, float]]) -> list[str]:
    """Section 2: the paper's regenerative power beside power_generated_*, with its definition checked."""
    r, se = study.rows, study.stderr
    reg = ref["regeneration"]
    implied = math.sqrt(3.0) * reg["lqr_force_em_rms"] * reg["suspension_velocity"]
    lines = ["| row | ours: RMS [W] | paper: RMS [W] | ours: peak [W] | paper: peak [W] | ours: into the load "
             "i^2 Ra, RMS [W] |", "|---|---|---|---|---|---|"]
    for row in ("lqr", "pid"):
        lines.append(f"| {row} | {_cell(r[row]['power_generated_rms'], se[row]['power_generated_rms'], 1, 1)} | "
                     f"{paper[row]['power_generated_rms']:g} | "
                     f"{_cell(r[row]['power_generated_peak'], se[row]['power_generated_peak'], 1, 0)} | "
                     f"{paper[row]['power_generated_peak']:g} | {r[row]['power_load_rms']:.1f} |")
    ours = r["lqr"]
    ours_implied = math.sqrt(3.0) * ours["force_em_rms"] * ours["velocity_rms"]
    return lines + ["", (
        "The paper's regenerative power (section 4.4) is the RMS of ke^2 (xs' - xt')^2 / (Ra + R0): the "
        "generator's total electrical power e i = i^2 (Ra + R0) = F_e v (without inductance), not the power "
        "into the load i^2 Ra (half of it at Ra = R0). Its own numbers confirm the definition: for "
        "F_e = c_e v with Gaussian v, RMS(F_e v) = sqrt(3) RMS(F_e) RMS(v), and its F_e RMS "
        f"{reg['lqr_force_em_rms']:g} N with its vibration velocity {reg['suspension_velocity']:g} m/s give "
        f"{implied:.1f} W against its {reg['lqr_power_rms']:g} W RMS. So we compare with `power_generated_*` "
        f"(e i). The same identity on our LQR row: sqrt(3) x {ours['force_em_rms']:.1f} N x "
        f"{ours['velocity_rms']:.4f} m/s = {ours_implied:.1f} W against our {ours['power_generated_rms']:.1f} W "
        "(exact only for a constant ke and Gaussian v). RMS values are pooled over the roads; peaks are the "
        f"mean of the per-road maxima over {study.config.duration - study.config.warmup:g} s records and grow "
        "with record length, so they compare loosely. Fig 23 draws one road; its legend gives that trace's "
        "own RMS and peak.")]


SENSITIVITY = (("sma_rms", "SMA RMS [m/s^2]", 1.0, 4), ("dtl_rms", "DTL RMS [N]", 1.0, 1),
               ("sws_rms", "SWS RMS [mm]", 1e3, 2), ("sws_peak", "max SWS [mm]", 1e3, 1),
               ("sws_over_limit_fraction", "time beyond the stroke limit [%]", 100.0, 2),
               ("psi", "psi", 1.0, 4), ("power_generated_rms", "e i RMS [W]", 1.0, 1))


def _sensitivity_lines(study: _Study) -> list[str]:
    """One line per row: each metric as "paper -> default (change +- paired s.e.)"."""
    a, b = study.results["paper"], study.results["default"]
    metrics = [m for m in SENSITIVITY if m[0] in a["passive"] and m[0] in b["passive"]]
    lines = ["| row | " + " | ".join(label for _, label, _, _ in metrics) + " |",
             "|---|" + "---|" * len(metrics)]
    for row in ROWS:
        cells = []
        for key, _, scale, nd in metrics:
            if row == "passive" and key in NOT_FOR_PASSIVE:
                cells.append("")
                continue
            text = f"{scale * a[row][key]:.{nd}f} -> {scale * b[row][key]:.{nd}f}"
            if key == "psi":
                text += f" ({b[row]['psi'] - a[row]['psi']:+.4f})"
            elif a[row][key]:
                text += f" ({_pct_se(_change(study.per_road['default'][row], study.per_road['paper'][row], key))})"
            if key == "sws_peak":
                hits = [study.over_limit(row, name) for name in VEHICLES]
                if any(hits):
                    text += f" **over the limit on {hits[0]} (paper) / {hits[1]} (default) of {len(study.seeds)} roads**"
            cells.append(text)
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return lines


def write_report(study: _Study, sweep, claim_list, ref, ref_file, bench, figures, wall,
                 exact: Mapping[str, Mapping[str, float]]) -> Path:
    paper = _paper_numbers(ref)
    r = study.rows
    cfg = study.config
    damping, regen = ref["elemrd"]["bench_damping"], ref["elemrd"]["bench_regeneration"]
    proto_force = " / ".join(f"{v:g}" for v in damping["peak_force"])
    proto_emf = " / ".join(f"{v:g}" for v in regen["emf_rms"])
    q = ref["lqr"]
    paper_q_ratios = f"{q['q2'] / q['q1']:.3g} and {q['q3'] / q['q1']:.3g}"
    gaps = [paper["passive"][k] / r["passive"][k] - 1 for k in ("sma_rms", "dtl_rms", "sws_rms")]
    passive_gap = (f"{-100 * max(gaps):.0f}-{-100 * min(gaps):.0f} % *below*" if max(gaps) < 0 else
                   f"{100 * min(gaps):+.0f} to {100 * max(gaps):+.0f} % from")
    ep, ef, eq = exact["passive"], exact["formula"], exact["prose"]
    exact_sws, exact_sma = ef["sws_rms"] / ep["sws_rms"] - 1, eq["sma_rms"] / ep["sma_rms"] - 1
    same_sign = (exact_sws * study.change("lqr", "sws_rms")[0] > 0
                 and exact_sma * study.change("lqr_prose", "sma_rms")[0] > 0)
    sws_bullet = ("- **The paper's SWS change for its LQR** "
                  + ("does not follow from its printed formulation (section above): with the formula's "
                     f"assignment even the exact unclipped LQR on the paper's own linear model changes SWS by "
                     f"{100 * exact_sws:+.1f} % against passive, and the prose's assignment changes SMA by "
                     f"{100 * exact_sma:+.1f} %. " if exact_sws > 0 else
                     f"(section above): the exact unclipped LQR changes SWS by {100 * exact_sws:+.1f} %. ")
                  + ("Our simulated rows have the same signs; the clipped ELEMRD changes the size of these "
                     "effects, not their direction." if same_sign else
                     "Our simulated rows differ in sign from the exact unclipped ones here: the clipped ELEMRD "
                     "changes the direction of at least one effect."))
    limit = study.vehicle.car.stroke_limit
    flagged = [row for row in ROWS if study.over_limit(row, "paper")]
    flagged_default = [row for row in ROWS if study.over_limit(row, "default")]
    differences = vehicle_differences(study.vehicles["paper"], study.vehicles["default"])
    has_fraction = "sws_over_limit_fraction" in r["passive"]
    lines = [
        "# The paper's section 5 study, regenerated",
        "",
        f"`regen-mj reproduce{' --quick' if study.s is QUICK else ''}`: ISO 8608 class C "
        f"({cfg.road.convention} intensity, n1 = {cfg.road.cutoff_spatial_frequency} /m), {cfg.speed:g} m/s, "
        f"the shipped vehicle `paper` (the car of Table 7 and the ELEMRD as printed), Ra = R0 = 11.5 ohm, "
        f"dt = {cfg.dt} s. Every row drives the same {len(study.seeds)} road realisations (seeds "
        f"{study.seeds[0]}-{study.seeds[-1]}), {cfg.duration - cfg.warmup:g} s each after a {cfg.warmup:g} s "
        "warm-up; RMS values are pooled over the roads (root mean square), +- is the standard error across "
        "roads; changes against passive (or between vehicles) carry the *paired* standard error (leave-one-"
        f"road-out, same roads in both rows); peaks are the mean of the per-road maxima. Wall time {wall:.0f} s.",
        "",
        f"The paper's numbers: {ref_file}.",
        "",
        "## Controllers",
        "",
    ]
    for row in ROWS:
        desc = {k: v for k, v in study.controllers[row].items() if k != "controller"}
        lines.append(f"- **{row}** ({LABELS[row]}): `{json.dumps(desc, default=str)[:300]}`")
    for name in ("lqr", "pid"):
        t = study.tuning.get(name)
        if t:
            meta = t["metadata"]
            lines.append(f"- {name} tuned weights: {t['source']}; made by `{meta.get('command', '?')}` "
                         f"(NSGA-II pop {meta.get('pop')}, {meta.get('gens')} gens, {meta.get('duration')} s road, "
                         f"seed {meta.get('seed')}, road seeds {meta.get('road_seeds')}, vehicle "
                         f"{meta.get('vehicle', 'not recorded (the paper model)')}); on its tuning road "
                         f"psi = {meta.get('tuned_psi', float('nan')):.4f}.")
    lines += ["", "## Table 8 and section 5.2 beside ours (`paper` vehicle)", ""]
    lines += _table8_lines(study, paper)
    lines += ["", "psi = 0.65 (BA_p - BA)/BA_p + 0.35 (DTL_p - DTL)/DTL_p against our passive row (the paper's "
              "against its own); its +- is paired.", "",
              f"Stroke: the `paper` vehicle has no bump stop (as printed), so nothing stops the suspension at its "
              f"{1e3 * limit:g} mm working space (the paper's tuning constraint). "
              + (f"Rows beyond it on some road: {', '.join(f'**{row}**' for row in flagged)}; their SWS and "
                 "forces there describe a suspension travelling further than the real one can. "
                 if flagged else "No row exceeds it on any road. ")
              + ("" if has_fraction else "(This build reports no time fraction beyond the limit; the flag "
                 "is on max |SWS|.)"),
              "", "## The paper's LQR weights: both readings (Table 8's SWS)", ""]
    lines += _readings_lines(study, exact, paper)
    lines += ["", "## Regenerated power, like for like (Fig 23, section 5.2)", ""]
    lines += _power_lines(study, ref, paper)
    lines += ["", "## Sensitivity: every row again on the `default` vehicle", "",
              "Each cell: `paper` vehicle -> `default` vehicle (change, +- paired s.e.); same roads, controllers "
              "and weights (the tuned weights were tuned on the `paper` vehicle). "
              "The `default` vehicle differs from `paper` in: " + ("; ".join(differences) if differences else
                                                                  "nothing (the two files agree)") + ".",
              ""]
    lines += _sensitivity_lines(study)
    lines += ["", (f"Rows beyond the {1e3 * limit:g} mm stroke limit on the `default` vehicle: "
                   + (", ".join(f"**{row}**" for row in flagged_default) if flagged_default else "none") + ".")]
    lines += ["", "## The paper's qualitative claims (`paper` vehicle)", "",
              "| claim | holds in our model | evidence |", "|---|---|---|"]
    for c in claim_list:
        lines.append(f"| {c['claim']} | {'yes' if c['holds'] else '**no**'} | {c['evidence']} |")
    lines += ["", "## Load resistance sweep (Fig 25), LQR with the paper's weights", "",
              "| Ra [ohm] | F_a RMS [N] | F_e RMS [N] | SMA RMS [m/s^2] | DTL RMS [N] | generated e i, mean [W] | "
              "into the load i^2 Ra, mean [W] |",
              "|---|---|---|---|---|---|---|"]
    for k, ra in enumerate(sweep["ra"]):
        lines.append(f"| {ra:g} | {sweep['force_mr_rms'][k]:.1f} | {sweep['force_em_rms'][k]:.1f} | "
                     f"{sweep['sma_rms'][k]:.4f} | {sweep['dtl_rms'][k]:.1f} | "
                     f"{sweep['power_generated_mean'][k]:.2f} | {sweep['power_load_mean'][k]:.2f} |")
    tuned_peaks = ", ".join(f"{n} {1e3 * t['metadata'].get('tuned_sws_peak', float('nan')):.1f} mm"
                            for n, t in study.tuning.items())
    lines += ["", f"({len(sweep['seeds'])} road(s), seeds {sweep['seeds']}.)", "",
              "## Bench (Figs 11-13)", "",
              f"Peak damping force at 8.3 Hz, 10 mm (0 / 0.5 / 1 / 1.5 A): "
              f"{' / '.join(f'{v:.0f}' for v in bench['peak_force'])} N (prototype {proto_force} N: "
              "identified from these points, so equal by construction). Open-circuit EMF RMS at 5 Hz, 5 / 10 mm: "
              f"{' / '.join(f'{v:.2f}' for v in bench['emf_rms'])} V (prototype {proto_emf} V, likewise).",
              "", "## Why our numbers differ from the paper's", "",
              "- **Road intensity convention.** We drive an ISO 8608 class C road (one-sided PSD, "
              "Gd(n0) = 256e-6 m^3). The paper's printed filter taken literally gives twice that variance "
              f"(RMS x1.41); its passive row instead lies {passive_gap} our passive row (which matches the "
              "exact ISO values within its error, docs/analysis.md), i.e. it ran at a lower intensity than "
              "ISO's. Every RMS scales with the road amplitude, so compare the *percentage changes vs passive* "
              "(last two columns) rather than absolute values; the powers scale with its square.",
              "- **Realisation length.** The paper reports one simulation of unstated length; over 10 s "
              "a single RMS scatters by about 5 % (SMA), 3.5 % (DTL) and 11 % (SWS) (docs/analysis.md). "
              "Peaks grow with the record length.",
              sws_bullet,
              "- **The ke(x) curve.** The paper shows ke(x) only as a figure; the `paper` vehicle's is a cosine "
              "fitted to the two bench EMF points (docs/elemrd.md). F_e, the generated power and the F_a that "
              "the LQR asks for depend on it directly.",
              "- **PID structure and gains.** The paper gives neither; ours is a PID on the body velocity "
              "(controllers/pid.py) tuned with the same NSGA-II problem, so the PID row reproduces the "
              "paper's *kind* of controller, not its numbers.",
              f"- **Tuned weights.** Our tuned LQR has q2/q1 = {_ratio(study, 'q2')} and q3/q1 = "
              f"{_ratio(study, 'q3')} (the paper's: {paper_q_ratios}); the weights are only meaningful up to "
              "a common factor (Q, R, N all scale with Q0), and each Pareto point P is picked on its own model "
              "and road. The stroke constraint max|SWS| <= 40 mm shapes the tuned fronts (P's peak on its "
              f"tuning road: {tuned_peaks}); a peak on one short road is a weak guarantee on longer ones.",
              "", "We do not adjust the model to hit published numbers.", "", "## Figures", ""]
    for fig in figures:
        lines.append(f"![{fig.stem}]({fig.name})")
        lines.append("")
    path = study.out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def reproduce(out: str | Path, *, quick: bool = False, retune: bool = False, seed: int = 0,
              reference: str | None = None, nthread: int = 0, progress: bool | None = None,
              settings: Settings | None = None) -> dict[str, Any]:
    """Run the study into folder ``out``; returns {"report", "table", "files", "wall_seconds"}.

    ``reference``: a file with the paper's numbers in the packaged file's format (default: the
    packaged ``regen_mj/data/wei2025.toml``); it is read and validated before anything runs, and a
    missing, empty or malformed file raises ParameterError.
    """
    t0 = time.perf_counter()
    out = Path(out)
    if out.exists() and not out.is_dir():
        from .errors import OutputError

        raise OutputError(f"--out {str(out)!r}: exists and is not a folder; not written")
    ref = load_reference(reference)
    ref_file = (f"`{reference}` (given with --reference)" if reference is not None else
                f"the packaged `regen_mj/data/{packaged_path().name}`")
    settings = settings or (QUICK if quick else Settings())
    out.mkdir(parents=True, exist_ok=True)
    tunes = retune or quick or not all(preset_path(name).is_file() for name in ("lqr", "pid"))
    study = _Study(out, settings, seed, nthread, progress, tunes=tunes)

    weights = {name: study.tuned(name, retune, quick) for name in ("lqr", "pid")}
    for name in VEHICLES:
        study.simulate_rows(weights, name)
    sweep = study.ra_sweep(weights)
    exact = exact_lqr(study.vehicle.car, study.config.road, study.config.speed, ref["lqr"])
    study.say("figures", settings.duration)
    figures = []
    for name in ("lqr", "pid"):
        fig = _front_figure(study, name, out / f"fig19_20_pareto_{name}.png")
        if fig is not None:
            figures.append(fig)
    figures += [fig_time_histories(study, out / "fig21_time.png"), fig_psd(study, out / "fig22_psd.png"),
                fig_power(study, out / "fig23_power.png"), fig_forces(study, out / "fig24_forces.png"),
                fig_ra(sweep, out / "fig25_ra.png")]
    bench_figs, bench = fig_bench(study.vehicle, out)
    figures += bench_figs
    claim_list = claims(study, sweep)

    def rows_of(name: str) -> dict[str, Any]:
        return {row: {**study.results[name][row], "stderr": study.errors[name][row],
                      "change_vs_passive": {k: dict(zip(("value", "stderr"), study.change(row, k, name)))
                                            for k in study.results[name][row] if k != "psi"
                                            and study.results[name]["passive"].get(k)},
                      "roads_over_stroke_limit": study.over_limit(row, name)}
                for row in ROWS}

    table = {
        "rows": {row: {**values, "controller": study.controllers[row]} for row, values in rows_of("paper").items()},
        "vehicle": "paper",
        "sensitivity": {"vehicle": "default", "rows": rows_of("default"),
                        "differences": vehicle_differences(study.vehicles["paper"], study.vehicles["default"])},
        "exact_unclipped_lqr": exact,
        "config": {**study.config.describe(), "seeds": study.seeds},
        "paper": _paper_numbers(ref),
        "claims": claim_list,
        "ra_sweep": sweep,
        "tuning": {k: {kk: vv for kk, vv in v.items() if kk != "metadata"} | {"metadata": {
            kk: vv for kk, vv in v["metadata"].items() if not kk.startswith("front_")}}
                   for k, v in study.tuning.items()},
    }
    table_path = out / "table8.json"
    table_path.write_text(json.dumps(jsonable(table, nan_to_none=True), indent=2, allow_nan=False) + "\n")
    wall = time.perf_counter() - t0
    report = write_report(study, sweep, claim_list, ref, ref_file, bench, figures, wall, exact)
    study.finish()
    files = [*study.files, *figures, table_path, report]
    return {"report": report, "table": table_path, "files": files, "wall_seconds": wall}
