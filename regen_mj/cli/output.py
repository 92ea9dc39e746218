"""What the ``regen-mj`` commands print and write: number formats, the metrics table, JSON,
warnings on stderr, and a run's --html / --mcap outputs.

Below the command modules of `regen_mj.cli`, which import it; it imports none of them.
Units are printed beside every value (`ROWS`, `REPORT_UNITS`: SI).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

from .. import interrupts
from ..params import ParameterError, VehicleParams
from ..serialize import jsonable


def fmt(value: float) -> str:
    if value == 0:
        return "0"
    if abs(value) >= 1000 or abs(value) < 0.01:
        return f"{value:.4g}"
    return f"{value:.4f}" if abs(value) < 10 else f"{value:.2f}"


ROWS = (
    ("sma_rms", "SMA RMS", "m/s^2"),
    ("sma_wk_rms", "SMA RMS, ISO 2631-1 Wk-weighted", "m/s^2"),
    ("vdv", "vibration dose value (Wk)", "m/s^1.75"),
    ("crest_factor", "crest factor (Wk)", "-"),
    ("dtl_rms", "DTL RMS", "N"),
    ("sws_rms", "SWS RMS", "m"),
    ("sws_peak", "SWS peak", "m"),
    ("power_dissipated_mean", "damper power, mean F v", "W"),
    ("power_generated_mean", "generated power (e i, total electrical), mean", "W"),
    ("power_generated_rms", "generated power, RMS", "W"),
    ("power_generated_peak", "generated power, peak", "W"),
    ("power_load_mean", "power into the load (i^2 Ra), mean", "W"),
    ("power_load_rms", "power into the load, RMS", "W"),
    ("power_load_peak", "power into the load, peak", "W"),
    ("force_mr_rms", "MR adjustable force Fa, RMS", "N"),
    ("force_em_rms", "electromagnetic force Fe, RMS", "N"),
    ("power_coil_mean", "MR coil power I^2 R, mean", "W"),
    ("sws_over_limit_fraction", "time beyond the stroke limit", "-"),
    ("lift_off_fraction", "time with the wheel off the road", "-"),
    ("actuator_saturation_fraction", "time with the strut force clamped", "-"),
    ("self_powered_fraction", "self-powered: time the coil demand was met", "-"),  # docs/energy.md
    ("coil_shortfall_duration", "self-powered: coil shortfall, total", "s"),
    ("energy_net_per_km", "self-powered: net energy into the store", "J/km"),
    ("store_voltage_final", "self-powered: store voltage at the end", "V"),
)


def table(columns: list[tuple[str, dict[str, Any]]]) -> str:
    width = max(len(label) + len(unit) + 3 for _, label, unit in ROWS)
    head = " " * width + "".join(f"{name:>16}" for name, _ in columns)
    lines = [head]
    for key, label, unit in ROWS:
        if not any(key in col for _, col in columns):
            continue
        cells = "".join(f"{fmt(col[key]) if key in col else '-':>16}" for _, col in columns)
        lines.append(f"{label + ' [' + unit + ']':<{width}}{cells}")
    return "\n".join(lines)


def warmup_note(config) -> str:
    """`` (the default warm-up, shortened to half the run)`` when that is what ran, else ''."""
    from ..rollout import DEFAULT_WARMUP

    if getattr(config, "warmup_is_default", False) and config.warmup < DEFAULT_WARMUP:
        return f" (the default {DEFAULT_WARMUP:g} s warm-up, shortened to half the {config.duration:g} s run)"
    return ""


def warn_regime(metrics: dict[str, Any], label: str = "", bump_stop: bool = False) -> None:
    """One ``regen-mj: warning:`` line on stderr per valid-regime fraction above 1 % (metrics.py);
    with ``bump_stop`` the stroke is not warned about (the stops are modelled)."""
    from ..metrics import regime_warnings

    for line in regime_warnings(metrics, label=label, bump_stop=bump_stop):
        print(f"regen-mj: warning: {line}", file=sys.stderr)


def describe_run(config, vehicle: VehicleParams) -> str:
    load = vehicle.elemrd.load_resistance
    return (
        f"ISO 8608 class {config.road.road_class} road ({config.road.generator}, {config.road.convention} "
        f"intensity), {config.speed:g} m/s, {config.duration:g} s at dt = {config.dt:g} s, seed "
        f"{config.seed}; RMS over t >= {config.warmup:g} s{warmup_note(config)}; generator load "
        f"{'open' if math.isinf(load) else f'{load:g} ohm'}"
        + (f"; generator tables from {vehicle.elemrd.generator.source or 'the vehicle file'}"
           if vehicle.elemrd.generator is not None else "")
    )


def run_with_outputs(args: argparse.Namespace, controller, config, vehicle: VehicleParams, *, runner=None):
    """`run` with the --html / --mcap sinks; paths are checked first, files appear only on success.

    ``runner(sink)`` runs the rollout (default: `regen_mj.rollout.run` of the quarter car; the
    full car passes its own, regen_mj/cli/full_car.py); ``vehicle`` is any parameter dataclass."""
    from ..rollout import run

    if runner is None:
        runner = lambda sink: run(controller, config, vehicle, record=False, sink=sink)  # noqa: E731
    html = getattr(args, "html", None)
    mcap = getattr(args, "mcap", None)
    if not html and not mcap:
        return runner(None)
    from ..files import check_output_file

    force = getattr(args, "force", False)
    if html:
        check_output_file(html, "--html", (".html", ".htm"), force=force)
    if mcap:
        check_output_file(mcap, "--mcap", (".mcap",), force=force)
    if html and mcap and Path(html).resolve() == Path(mcap).resolve():
        raise ParameterError("--html and --mcap name the same file")
    sinks = []
    replay = recorder = None
    if html:
        from ..viz.viewer import Replay

        replay = Replay()
        sinks.append(replay)
    if mcap:
        from ..mcaplog import McapRecorder

        recorder = McapRecorder(mcap, overwrite=force)
        sinks.append(recorder)

    def sink(block) -> None:
        for s in sinks:
            s(block)

    try:
        result = runner(sink)
        if recorder is not None:
            recorder.finish(result, extra={"vehicle": dataclasses.asdict(vehicle)})
    except BaseException as exc:
        interrupt = interrupts.interruption(exc) if isinstance(exc, Exception | KeyboardInterrupt) else None
        if interrupt is None:
            if recorder is not None:
                recorder.abort()
            raise
        # Ctrl-C or SIGTERM: keep what was logged, say where
        kept = recorder.abort(keep=True) if recorder is not None else None
        if kept is not None:
            raise type(interrupt)(f"the log up to the interruption is kept in {str(kept)!r}") from None
        if interrupt is exc:
            raise
        raise interrupt from None
    if replay is not None:
        from ..viz.viewer import write_html

        write_html(html, replay.commands(), title=f"regen-mj: {controller.describe()['controller']}",
                   overwrite=force)
    for path in (html, mcap):
        if path:
            print(f"wrote {path}", file=sys.stderr)
    return result


# Units of the `analytic` report keys (quarter and full car); every key printed has one.
REPORT_UNITS = {
    "sma_rms": "m/s^2", "sma_wk_rms": "m/s^2", "dtl_rms": "N", "sws_rms": "m", "velocity_rms": "m/s",
    "power_dissipated_mean": "W", "road_input_power": "W", "modes_hz": "Hz", "modes_hz_mujoco": "Hz",
    "corner_sprung_mass": "kg", "decoupling_inertias": "kg m^2", "pitch_inertia": "kg m^2",
    "roll_inertia": "kg m^2", "static_tire_load": "N", "static_suspension_deflection": "m",
}


def with_unit(key: str, value: Any) -> str:
    unit = REPORT_UNITS.get(key, "")
    if isinstance(value, dict):
        return ", ".join(f"{k} {with_unit(k, v)}" for k, v in value.items())
    text = ", ".join(f"{float(v):.5g}" for v in value) if isinstance(value, (list, tuple)) else (
        fmt(float(value)) if isinstance(value, (int, float)) else str(value))
    return f"{text} {unit}".rstrip()


def print_report(report: dict[str, Any]) -> None:
    """One line a key: ``name  value(s) unit`` (units from `REPORT_UNITS`)."""
    width = max(map(len, report), default=0)
    for key, value in report.items():
        print(f"{key:>{width}}  {with_unit(key, value)}")


def dumps(value: Any) -> str:
    """One JSON document; NaN (a metric with no value) is null, so the output is always valid
    JSON (a bare ``NaN`` token is not)."""
    return json.dumps(jsonable(value, nan_to_none=True), allow_nan=False)


def out_dir(args: argparse.Namespace, text: str, *, command: str, marker) -> Path:
    """The checked --out folder of a command that writes several files (regen_mj/files.py)."""
    from ..files import check_output_dir

    return check_output_dir(text, "--out", command=command, marker=marker,
                            force=getattr(args, "force", False))
