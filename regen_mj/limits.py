"""What one command may ask of the machine, checked before anything is allocated.

A duration of 1e23 s, a timestep of 1e-9 s or a population of 10**12 used to reach numpy (which
asked for tens of GiB and died with a traceback) or to run for ever. Each command estimates the
memory it will hold and the simulation steps it will take from its options, and refuses in one
line, stating the bound, when the memory exceeds what the machine has available now or the work
exceeds `MAX_SIM_STEPS`.

The memory figures are measured, not derived: a quarter-car run holds about 117 bytes per
physics step for its road (profile, heightfield and model copies; 178 MB peak RSS at 60 s,
305 MB at 600 s on the project's machines), counted here as `ROAD_BYTES_PER_STEP`; the benchmark
holds its open-loop inputs and recorded states, (5 + 5 + 13) float64 per simulation-step.
"""

from __future__ import annotations

import os

from .errors import ParameterError
from .road import ROAD_MARGIN

MAX_SIM_STEPS = 10**11
"""Most simulation-steps one command may take (simulations x steps): about 28 hours at 1 us a
step, far beyond any study here; more is a typo, not a study."""

ROAD_BYTES_PER_STEP = 128  # memory held per physics step of one road [bytes] (measured: ~117)
BENCH_BYTES_PER_SIM_STEP = 8 * (5 + 5 + 13)  # bench: ctrl + mocap in, full state and sensors out
BATCH_BYTES_PER_SIM = 64 * 1024  # one simulation of a batch: MjData, buffers [bytes] (generous)
EVALUATION_BYTES = 512  # tune: one candidate's record in the history [bytes]


def available_memory() -> int:
    """Bytes of memory available now (MemAvailable on Linux; else physical memory)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return 8 << 30


def _gib(nbytes: float) -> str:
    return f"{nbytes / (1 << 30):.3g} GiB"


def check_work(sim_steps: float, what: str, options: str) -> None:
    """ParameterError if ``sim_steps`` (simulations x steps) exceeds `MAX_SIM_STEPS`."""
    if sim_steps > MAX_SIM_STEPS:
        raise ParameterError(
            f"{what} would take {sim_steps:.3g} simulation-steps ({options}); accepted is at most "
            f"{MAX_SIM_STEPS:.0e} (about {MAX_SIM_STEPS * 1e-6 / 3600:.0f} hours at 1 us a step)")


def check_memory(nbytes: float, what: str, options: str) -> None:
    """ParameterError if ``nbytes`` exceeds the memory available now."""
    free = available_memory()
    if nbytes > free:
        raise ParameterError(
            f"{what} would need about {_gib(nbytes)} of memory ({options}); accepted is at most the "
            f"{_gib(free)} available now")


def steps_of(duration: float, dt: float) -> float:
    """Physics steps of a run, as a float (no overflow for absurd inputs)."""
    return duration / dt


def check_rollout(duration: float, dt: float, *, nsim: int = 1, nroads: int = 1,
                  runs: float = 1, what: str = "the run", speed: float | None = None,
                  spacing: float | None = None) -> None:
    """Bound a rollout (or ``runs`` of them, as in tuning) of ``nsim`` simulations on ``nroads``
    roads: work within `MAX_SIM_STEPS`, memory within what is available. With ``speed`` [m/s]
    the road's samples (one a step, at spacing speed x dt) include the road generated past the
    run's end (`regen_mj.road.ROAD_MARGIN` metres): at 1e-6 m/s that margin alone is 1e10
    samples, which ran out of memory instead of being refused. A road sampled at another
    ``spacing`` [m] (a task's ``road_spacing``) counts (u T + margin) / spacing samples, or a
    sample a step if that is more (the per-step road lookup)."""
    steps = steps_of(duration, dt)
    options = f"duration {duration:g} s / dt {dt:g} s = {steps:.3g} steps" + (
        f" x {nsim} simulations" if nsim > 1 else "") + (f" x {runs:g} batches" if runs > 1 else "")
    road_samples = steps
    if speed is not None and speed > 0 and spacing is not None and spacing > 0:
        road_samples = max(steps, (speed * duration + ROAD_MARGIN) / spacing)
        options += (f"; speed {speed:g} m/s, road spacing {spacing:g} m: the road is {road_samples:.3g} "
                    "samples")
    elif speed is not None and speed > 0:
        margin = ROAD_MARGIN / (speed * dt)
        road_samples = steps + margin
        options += f"; speed {speed:g} m/s: the road's {ROAD_MARGIN:g} m past the end is {margin:.3g} samples"
    check_work(steps * nsim * runs, what, options)
    check_work(road_samples * nroads, what, options)
    check_memory(road_samples * ROAD_BYTES_PER_STEP * nroads + nsim * BATCH_BYTES_PER_SIM, what, options)


def bound_text(limit: float, digits: int = 3) -> str:
    """``limit`` rounded DOWN to ``digits`` significant digits, as text: a bound printed in a
    message ("dt <= 0.000534 s") is then itself accepted, which a rounded-to-nearest one
    ("<= 0.000535 s" for 0.0005349) is not."""
    import math

    if not (math.isfinite(limit) and limit > 0):
        return f"{limit:g}"
    text = f"{limit:.{digits}g}"
    while float(text) > limit:
        step = 10.0 ** (math.floor(math.log10(float(text))) - (digits - 1))
        text = f"{float(text) - step:.{digits}g}"
    return text
