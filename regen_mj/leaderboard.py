"""A leaderboard: every shipped control law on ISO 8608 road classes and speeds, on common roads.

For each condition (road class, speed) every entry drives the same ``nroads`` road realisations
(seeds ``seed .. seed + nroads - 1``, the same for every entry: common random roads), one batched
rollout per entry. Per road the scores are taken against the passive reference on *that* road
(paired), then averaged over the roads; each value carries the standard error of that mean over
the roads (sample standard deviation / sqrt(nroads)).

Columns: ``psi`` (the paper's score, regen_mj.metrics.psi, 0.65 comfort + 0.35 handling against
the passive car), ``psi_wk`` (the same with the Wk-weighted RMS as comfort), ``sma_rms``,
``sma_wk_rms`` [m/s^2], ``dtl_rms`` [N], ``sws_peak`` [m] (the largest over the road's metric
window) and ``power_generated_mean`` [W] (e i; 0 for the ideal passive damper).
"""

from __future__ import annotations

import csv
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from .errors import ParameterError, RegenMjError
from .metrics import psi as psi_score
from .params import VehicleParams, default_vehicle
from .road import RoadSpec
from .serialize import jsonable

ROAD_CLASSES = ("B", "C", "D", "E")
SPEEDS = (10.0, 20.0, 30.0)  # [m/s]
COLUMNS = ("psi", "psi_wk", "sma_rms", "sma_wk_rms", "dtl_rms", "sws_peak", "power_generated_mean")
UNITS = {"psi": "-", "psi_wk": "-", "sma_rms": "m/s^2", "sma_wk_rms": "m/s^2", "dtl_rms": "N",
         "sws_peak": "m", "power_generated_mean": "W"}


@dataclass(frozen=True)
class Entry:
    """One row of the leaderboard: a registered controller with fixed options, or a weights preset."""

    label: str
    controller: str
    options: dict[str, float] = field(default_factory=dict)
    weights: str | None = None  # shipped preset name or file (controllers/presets)

    def build(self, vehicle: VehicleParams):
        from .control import make_controller

        name, options = self.controller, dict(self.options)
        if self.weights is not None:
            from regen_mj.controllers.weights import read_weights

            name, options = read_weights(self.weights)
        if name == "passive":
            options.setdefault("damping", vehicle.car.passive_damping)
            return make_controller(name, **options)
        if name == "constant-current":
            return make_controller(name, max_current=vehicle.elemrd.max_current, **options)
        return make_controller(name, vehicle=vehicle, **options)


def default_entries(vehicle: VehicleParams | None = None) -> list[Entry]:
    """Every shipped quarter-car law at its defaults, the MR current at both ends, and the tuned
    presets: passive, constant-current 0 A and I_max, lqr-paper, lqr-tuned, pid, pid-tuned,
    skyhook, groundhook, hybrid (`lqr` with its defaults is lqr-paper, so it is not repeated)."""
    vehicle = vehicle or default_vehicle()
    imax = vehicle.elemrd.max_current
    return [
        Entry(f"passive {vehicle.car.passive_damping:g} N s/m", "passive"),
        Entry("ELEMRD 0 A", "constant-current", {"current": 0.0}),
        Entry(f"ELEMRD {imax:g} A", "constant-current", {"current": imax}),
        Entry("lqr-paper", "lqr-paper"),
        Entry("lqr-tuned", "lqr", weights="lqr-tuned"),
        Entry("pid", "pid"),
        Entry("pid-tuned", "pid", weights="pid-tuned"),
        Entry("skyhook", "skyhook"),
        Entry("groundhook", "groundhook"),
        Entry("hybrid", "hybrid"),
    ]


@dataclass
class Leaderboard:
    """Results: ``cells[(label, road_class, speed)]`` -> {column: (mean, standard error)} or an
    error string for a condition the law could not run (e.g. divergence)."""

    entries: list[Entry]
    road_classes: tuple[str, ...]
    speeds: tuple[float, ...]
    road_seeds: list[int]
    duration: float
    warmup: float
    dt: float
    cells: dict[tuple[str, str, float], dict[str, tuple[float, float]] | str]
    wall_seconds: float = 0.0

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for e in self.entries:
            for rc in self.road_classes:
                for u in self.speeds:
                    cell = self.cells[(e.label, rc, u)]
                    row: dict[str, Any] = {"controller": e.label, "road_class": rc, "speed": u}
                    if isinstance(cell, str):
                        row["error"] = cell
                    else:
                        for k in COLUMNS:
                            row[k], row[f"{k}_se"] = cell[k]
                    out.append(row)
        return out

    def describe(self) -> dict[str, Any]:
        return {"road_classes": list(self.road_classes), "speeds": list(self.speeds),
                "road_seeds": self.road_seeds, "duration": self.duration, "warmup": self.warmup, "dt": self.dt,
                "units": UNITS, "entries": [{"label": e.label, "controller": e.controller, "options": e.options,
                                             "weights": e.weights} for e in self.entries],
                "wall_seconds": self.wall_seconds, "rows": self.rows()}

    def markdown(self, column: str = "psi") -> str:
        """One table of ``column`` (mean +- s.e.): a row per law, a column per (class, speed)."""
        conds = [(rc, u) for rc in self.road_classes for u in self.speeds]
        head = "| law | " + " | ".join(f"{rc} {u:g} m/s" for rc, u in conds) + " |"
        lines = [head, "|---|" + "---|" * len(conds)]
        digits = 3 if column.startswith("psi") else 4
        for e in self.entries:
            cells = []
            for rc, u in conds:
                cell = self.cells[(e.label, rc, u)]
                cells.append("failed" if isinstance(cell, str) else
                             f"{cell[column][0]:.{digits}g} +- {cell[column][1]:.2g}")
            lines.append(f"| {e.label} | " + " | ".join(cells) + " |")
        return "\n".join(lines)

    def write(self, out: str | Path) -> list[Path]:
        """DIR/leaderboard.csv (one row per law and condition), .json, .md (a table per column), .png."""
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        rows = self.rows()
        fields = ["controller", "road_class", "speed", *(x for k in COLUMNS for x in (k, f"{k}_se")), "error"]
        csv_path = out / "leaderboard.csv"
        with open(csv_path, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            for row in rows:
                w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
        json_path = out / "leaderboard.json"
        json_path.write_text(json.dumps(jsonable(self.describe()), indent=1, allow_nan=False) + "\n")
        md_path = out / "leaderboard.md"
        parts = [f"# Leaderboard\n\n{len(self.road_seeds)} common roads per condition (seeds "
                 f"{self.road_seeds[0]}..{self.road_seeds[-1]}), {self.duration:g} s each, metrics over "
                 f"t >= {self.warmup:g} s, dt = {self.dt:g} s; mean +- standard error over the roads.\n"]
        for k in COLUMNS:
            parts.append(f"## {k} [{UNITS[k]}]\n\n{self.markdown(k)}\n")
        md_path.write_text("\n".join(parts))
        png_path = plot_heatmap(self, out / "leaderboard.png")
        return [csv_path, json_path, md_path, png_path]


def run_leaderboard(
    entries: Sequence[Entry] | None = None,
    vehicle: VehicleParams | None = None,
    *,
    road_classes: Sequence[str] = ROAD_CLASSES,
    speeds: Sequence[float] = SPEEDS,
    nroads: int = 4,
    seed: int = 0,
    duration: float = 30.0,
    warmup: float = 5.0,
    dt: float = 5e-4,
    nthread: int = 0,
    progress: bool | None = None,
) -> Leaderboard:
    """Run every entry on every (road class, speed) on the same ``nroads`` roads; see the module."""
    from .engine import run_batch
    from .rollout import RunConfig

    vehicle = vehicle or default_vehicle()
    entries = list(entries) if entries is not None else default_entries(vehicle)
    if not entries or entries[0].controller != "passive" or entries[0].weights is not None:
        raise ParameterError("leaderboard: the first entry must be the passive reference")
    if not (isinstance(nroads, int) and nroads >= 2):
        raise ParameterError(f"nroads = {nroads!r}: accepted range is an integer >= 2 (standard errors need 2)")
    labels = [e.label for e in entries]
    if len(set(labels)) != len(labels):
        raise ParameterError(f"leaderboard: entry labels must be unique, got {labels}")
    for rc in road_classes:
        RoadSpec(road_class=rc)  # raises for an unknown class before any work
    configs = {(rc, float(u)): RunConfig(speed=float(u), duration=duration, dt=dt, warmup=warmup, seed=seed,
                                         road=RoadSpec(road_class=rc)) for rc in road_classes for u in speeds}
    controllers = [e.build(vehicle) for e in entries]  # bad options fail here, before any run
    seeds = [int(seed) + k for k in range(nroads)]
    show = progress if progress is not None else sys.stderr.isatty()
    bar = None
    if show:
        from tqdm import tqdm

        bar = tqdm(total=len(configs) * len(entries), unit="run", file=sys.stderr, leave=False, desc="leaderboard")
    t0 = time.perf_counter()
    cells: dict[tuple[str, str, float], dict[str, tuple[float, float]] | str] = {}
    try:
        for (rc, u), config in configs.items():
            passive = None
            for entry, controller in zip(entries, controllers):
                try:
                    m = run_batch(controller, config, vehicle, seeds=seeds, nthread=nthread).metrics
                except RegenMjError as exc:  # divergence, an invalid regime: recorded, not fatal
                    cells[(entry.label, rc, u)] = f"{type(exc).__name__}: {exc}"
                    if passive is None:
                        raise
                    continue
                finally:
                    if bar is not None:
                        bar.update(1)
                if passive is None:
                    passive = m
                per_road = {
                    "psi": psi_score(m["sma_rms"], m["dtl_rms"], passive["sma_rms"], passive["dtl_rms"]),
                    "psi_wk": psi_score(m["sma_wk_rms"], m["dtl_rms"], passive["sma_wk_rms"], passive["dtl_rms"]),
                    **{k: m[k] for k in COLUMNS if k in m},
                }
                cells[(entry.label, rc, u)] = {
                    k: (float(np.mean(v)), float(np.std(v, ddof=1) / math.sqrt(len(v)))) for k, v in per_road.items()}
    finally:
        if bar is not None:
            bar.close()
    return Leaderboard(entries=entries, road_classes=tuple(road_classes), speeds=tuple(float(u) for u in speeds),
                       road_seeds=seeds, duration=duration, warmup=warmup, dt=dt, cells=cells,
                       wall_seconds=time.perf_counter() - t0)


def plot_heatmap(board: Leaderboard, path: str | Path) -> Path:
    """Heatmaps, a row per law and a column per (class, speed): psi, psi_wk, and the change of the
    Wk-weighted RMS and of the DTL RMS against the passive car [%], each cell annotated."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conds = [(rc, u) for rc in board.road_classes for u in board.speeds]
    reference = board.entries[0].label

    def grid(fn) -> np.ndarray:
        out = np.full((len(board.entries), len(conds)), np.nan)
        for i, e in enumerate(board.entries):
            for j, (rc, u) in enumerate(conds):
                cell, ref = board.cells[(e.label, rc, u)], board.cells[(reference, rc, u)]
                if not isinstance(cell, str):
                    out[i, j] = fn(cell, ref)
        return out

    panels = [
        ("psi (paper: 0.65 SMA + 0.35 DTL vs passive)", grid(lambda c, r: c["psi"][0]), "RdBu", True),
        ("psi_wk (Wk-weighted comfort)", grid(lambda c, r: c["psi_wk"][0]), "RdBu", True),
        ("Wk-weighted SMA RMS vs passive [%]",
         grid(lambda c, r: 100 * (c["sma_wk_rms"][0] / r["sma_wk_rms"][0] - 1)), "RdBu_r", True),
        ("DTL RMS vs passive [%]", grid(lambda c, r: 100 * (c["dtl_rms"][0] / r["dtl_rms"][0] - 1)), "RdBu_r", True),
    ]
    fig, axes = plt.subplots(2, 2, figsize=(6 + 1.3 * len(conds), 2.2 + 0.75 * len(board.entries)),
                             constrained_layout=True)
    for ax, (title, data, cmap, _centred) in zip(axes.ravel(), panels):
        finite = data[np.isfinite(data)]
        # A robust colour range (85th percentile of |value|): one outlier law (the MR locked at
        # I_max on a smooth road) would otherwise wash out the differences between the others;
        # the cells beyond it saturate and still carry their numbers.
        lim = float(np.percentile(np.abs(finite), 85)) if finite.size else 1.0
        lim = lim if lim > 0 else 1.0
        image = ax.imshow(data, cmap=cmap, vmin=-lim, vmax=lim, aspect="auto")
        for i in range(data.shape[0]):
            for j in range(data.shape[1]):
                text = "failed" if not np.isfinite(data[i, j]) else f"{data[i, j]:.2f}" if "psi" in title else f"{data[i, j]:+.0f}"
                ax.text(j, i, text, ha="center", va="center", fontsize=7,
                        color="white" if np.isfinite(data[i, j]) and abs(data[i, j]) > 0.6 * lim else "black")
        ax.set_xticks(range(len(conds)), [f"{rc}\n{u:g} m/s" for rc, u in conds], fontsize=7)
        ax.set_yticks(range(len(board.entries)), [e.label for e in board.entries], fontsize=7)
        ax.set_title(title, fontsize=9)
        fig.colorbar(image, ax=ax, shrink=0.8)
    fig.suptitle(f"ISO 8608 classes x speeds, {len(board.road_seeds)} common roads x {board.duration:g} s each "
                 f"(better: blue)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def load_leaderboard(path: str | Path) -> Leaderboard:
    """A `Leaderboard` back from its ``leaderboard.json`` (to redraw the table or the heatmap)."""
    try:
        data = json.loads(Path(path).read_text())
        entries = [Entry(e["label"], e["controller"], dict(e.get("options") or {}), e.get("weights"))
                   for e in data["entries"]]
        cells: dict[tuple[str, str, float], dict[str, tuple[float, float]] | str] = {}
        for r in data["rows"]:
            key = (r["controller"], r["road_class"], float(r["speed"]))
            cells[key] = r["error"] if "error" in r else {k: (float(r[k]), float(r[f"{k}_se"])) for k in COLUMNS}
        return Leaderboard(entries=entries, road_classes=tuple(data["road_classes"]),
                           speeds=tuple(float(u) for u in data["speeds"]), road_seeds=list(data["road_seeds"]),
                           duration=float(data["duration"]), warmup=float(data["warmup"]), dt=float(data["dt"]),
                           cells=cells, wall_seconds=float(data.get("wall_seconds", 0.0)))
    except OSError as exc:
        from .errors import OutputError

        raise OutputError(f"leaderboard file {str(path)!r}: cannot read ({exc})") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise ParameterError(f"leaderboard file {str(path)!r}: not a leaderboard.json ({exc})") from None
