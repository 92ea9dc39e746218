"""Can a timestep integrate a vehicle, and did a run stay inside what MuJoCo can represent?

Before a run (`check_linear_modes`): the vehicle linearised about static equilibrium, mass matrix
M, stiffness K (springs, anti-roll bars, tires) and the strut damping C (the passive damper's
rate, or the ELEMRD's largest slope: C0 + the EM gain + the MR pre-yield slope C1_max /
sign_velocity), checked mode by mode against the timestep dt of MuJoCo's semi-implicit Euler:

* every undamped mode (``K phi = omega^2 M phi``) gets at least ``MIN_STEPS_PER_PERIOD`` steps per
  period (frequency error below 0.07 %; stability itself needs only omega dt < 2);
* every damping mode (``C phi = lambda M phi``) has ``lambda dt <= MAX_DAMPING_STEP`` (1.5): the
  strut force is computed from the state before the step (explicit), so a relative velocity
  decays by the factor 1 - lambda dt a step: monotone for lambda dt < 1, overshooting but decaying
  up to 2, growing beyond. 1.5 keeps a decay of at least a half a step. For a quarter car
  lambda = c (1/ms + 1/mt). (`regen_mj.strut.StrutDrive` keeps the ELEMRD's stricter monotone
  rule, lambda dt < 1, on the quarter car; the full car's default ELEMRD sits at 1.005.)

A failure is a `ParameterError` (bad input: the vehicle cannot be integrated at this dt) naming
the mode, its frequency or rate, the largest dt accepted and what else to change.

During a run (`WarningWatch`): MuJoCo's own warning counters (``mjData.warning``; in a
`mujoco.batch.Batch` its ``warning`` array, (nsim, mjNWARNING, 2) of [lastinfo, number]) are read
after every block of steps. MuJoCo resets a simulation whose acceleration is NaN, infinite or
huge (> 1e10) and goes on, so a finite state proves nothing; a rising counter does. The run then
fails with a `SimulationError` giving the time, the state and what to change.

While regen-mj runs MuJoCo it turns MuJoCo's own log (MUJOCO_LOG.TXT in the current folder, and
the same text on stderr) off (`quiet_mujoco_log`): the warning counters carry the information and
the error says it in one line.
"""

from __future__ import annotations

import contextlib
import math
from typing import Callable, Iterator, Sequence

import mujoco
import numpy as np
import scipy.linalg

from .errors import ParameterError, SimulationError

# A timestep is accepted when the fastest undamped mode gets at least this many steps per period:
# semi-implicit Euler then shifts that mode's frequency by (omega dt)^2 / 24 < 0.07 %.
MIN_STEPS_PER_PERIOD = 50
MAX_DAMPING_STEP = 1.5  # largest accepted lambda dt of a damping mode (see the module docstring)

WARNING_TEXT = {
    int(mujoco.mjtWarning.mjWARN_INERTIA): "a body inertia is too small",
    int(mujoco.mjtWarning.mjWARN_CONTACTFULL): "the contact buffer is full",
    int(mujoco.mjtWarning.mjWARN_CNSTRFULL): "the constraint buffer is full",
    int(mujoco.mjtWarning.mjWARN_BADQPOS): "NaN, Inf or huge value in the positions (qpos)",
    int(mujoco.mjtWarning.mjWARN_BADQVEL): "NaN, Inf or huge value in the velocities (qvel)",
    int(mujoco.mjtWarning.mjWARN_BADQACC): "NaN, Inf or huge value in the accelerations (qacc): the "
                                           "simulation is unstable",
    int(mujoco.mjtWarning.mjWARN_BADCTRL): "NaN, Inf or huge value in the controls (ctrl)",
}


def linear_mode_limits(mass: np.ndarray, stiffness: np.ndarray,
                       damping: np.ndarray | None = None) -> dict[str, float]:
    """Fastest undamped mode and fastest damping mode of ``M q'' + C q' + K q = 0``.

    Returns ``frequency`` [Hz] of the fastest undamped mode, ``dt_modes`` [s] (the timestep giving
    it MIN_STEPS_PER_PERIOD steps a period), ``damping_rate`` [1/s] (largest lambda of
    ``C phi = lambda M phi``, 0 without C) and ``dt_damping`` [s] (MAX_DAMPING_STEP / damping_rate,
    inf without C).
    """
    m = np.asarray(mass, dtype=float)
    omega2 = scipy.linalg.eigh(np.asarray(stiffness, dtype=float), m, eigvals_only=True)
    omega = math.sqrt(max(float(omega2[-1]), 0.0))
    out = {"frequency": omega / (2.0 * math.pi),
           "dt_modes": 2.0 * math.pi / omega / MIN_STEPS_PER_PERIOD if omega > 0 else math.inf,
           "damping_rate": 0.0, "dt_damping": math.inf}
    if damping is not None:
        rate = float(scipy.linalg.eigh(np.asarray(damping, dtype=float), m, eigvals_only=True)[-1])
        if rate > 0:
            out["damping_rate"], out["dt_damping"] = rate, MAX_DAMPING_STEP / rate
    return out


def check_linear_modes(dt: float, mass: np.ndarray, stiffness: np.ndarray,
                       damping: np.ndarray | None = None, *, what: str = "the vehicle",
                       damping_source: str = "the strut damping") -> None:
    """ParameterError unless ``dt`` integrates every mode of ``(M, C, K)`` (module docstring)."""
    limits = linear_mode_limits(mass, stiffness, damping)
    if not math.isfinite(limits["frequency"]) or not math.isfinite(limits["damping_rate"]):
        raise ParameterError(f"{what} has a non-finite mass, stiffness or damping: cannot be simulated")
    valid = isinstance(dt, (int, float)) and not isinstance(dt, bool) and math.isfinite(dt) and dt > 0
    if not (valid and dt <= limits["dt_modes"]):
        raise ParameterError(
            f"timestep dt = {dt!r} s: accepted range is 0 < dt <= {_printable_bound(limits['dt_modes'])} s "
            f"({MIN_STEPS_PER_PERIOD} steps per period of {what}'s fastest mode, "
            f"{limits['frequency']:.4g} Hz); lower dt, or make that mode slower (a larger mass, "
            "softer springs or tires)")
    if dt > limits["dt_damping"]:
        raise ParameterError(
            f"timestep dt = {dt!r} s: accepted range for {damping_source} is 0 < dt <= "
            f"{_printable_bound(limits['dt_damping'])} s (the explicit strut force on {what}'s fastest "
            f"damping mode, rate {limits['damping_rate']:.4g} 1/s, needs rate * dt <= {MAX_DAMPING_STEP:g}); lower dt or "
            "the damping, or raise the masses")


def _printable_bound(limit: float) -> str:
    """``limit`` in 4 significant digits, rounded down so that the printed value is accepted."""
    text = f"{limit:.4g}"
    if float(text) > limit:
        exponent = math.floor(math.log10(limit)) - 3
        text = f"{math.floor(limit / 10.0**exponent) * 10.0**exponent:.4g}"
    return text


def quarter_car_matrices(car) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, K, D) of a quarter car in [zs, zt]: D is the damping matrix of a unit strut rate. K is
    the stiffer of its states: with a bump stop fitted, the suspension resting on it (Ks + k_b)."""
    ms, mt, kt = car.sprung_mass, car.unsprung_mass, car.tire_stiffness
    ks = car.spring_stiffness + (car.bump_stop_stiffness if getattr(car, "bump_stop", False) else 0.0)
    unit = np.array([[1.0, -1.0], [-1.0, 1.0]])
    return np.diag([ms, mt]), np.array([[ks, -ks], [-ks, ks + kt]]), unit


DEGENERATE = ("accepted is a car whose static tire loads, static deflections and natural frequencies "
              "are finite numbers > 0 (masses, stiffnesses and inertias far inside the range of "
              "double-precision numbers)")
"""What `check_car` says is accepted."""


def check_car(car, matrices: Callable[[], tuple[np.ndarray, np.ndarray]], *, what: str) -> None:
    """ParameterError unless the static tire loads, static suspension and tire deflections
    (``car.static_tire_load`` etc., a number or one per corner) and the undamped natural
    frequencies of ``matrices()`` (M, K) are finite numbers > 0.

    A car beyond that (a 1e308 kg body: its weight overflows to inf) cannot be simulated or
    solved; every command that reads a vehicle refuses it here, before any work, with one line
    (the MuJoCo run failed with a divergence, the plugin with a NaN bias, the theory printed
    numbers after numpy's warnings)."""
    with np.errstate(all="ignore"):
        for quantity, unit in (("static_tire_load", "N"), ("static_suspension_deflection", "m"),
                               ("static_tire_deflection", "m")):
            value = np.asarray(getattr(car, quantity), dtype=float)
            if not (np.all(np.isfinite(value)) and np.all(value > 0)):
                shown = ", ".join(f"{v:.4g}" for v in np.atleast_1d(value))
                raise ParameterError(f"{what}: its {quantity.replace('_', ' ')} is {shown} {unit}; {DEGENERATE}")
        try:
            mass, stiffness = matrices()
            omega2 = scipy.linalg.eigh(np.asarray(stiffness, dtype=float), np.asarray(mass, dtype=float),
                                       eigvals_only=True)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise ParameterError(f"{what}: its natural frequencies cannot be computed ({exc}); "
                                 f"{DEGENERATE}") from None
        frequency = np.sqrt(np.abs(omega2)) / (2.0 * math.pi)
    if not (np.all(np.isfinite(omega2)) and np.all(omega2 > 0) and np.all(np.isfinite(frequency))
            and np.all(frequency > 0)):
        shown = ", ".join(f"{f:.4g}" if w >= 0 else "imaginary" for f, w in zip(frequency, omega2))
        raise ParameterError(f"{what}: its natural frequencies are {shown} Hz; {DEGENERATE}")


def check_vehicle(vehicle) -> None:
    """`check_car` for a quarter-car `VehicleParams` (or its `QuarterCarParams`)."""
    car = getattr(vehicle, "car", vehicle)
    check_car(car, lambda: quarter_car_matrices(car)[:2], what="the quarter car")


def strut_damping_rate(controller, elemrd) -> float | None:
    """The largest linearised strut damping [N s/m] a run can see: the ELEMRD's largest slope
    (``elemrd`` given), else the controller's ``damping`` (the passive damper, the largest of a
    batch), else None (an ideal-force law: its damping is not known before the run)."""
    if elemrd is not None:
        return 1.0 / elemrd.max_stable_timestep(1.0)  # relative mass 1 kg: 1 / slope
    damping = getattr(controller, "damping", None)
    if damping is None:
        return None
    values = np.asarray(damping, dtype=float)
    if values.size == 0:
        return None
    return float(np.max(np.abs(values)))


@contextlib.contextmanager
def quiet_mujoco_log() -> Iterator[None]:
    """MuJoCo's log (MUJOCO_LOG.TXT in the working folder, and stderr) off while the block runs.

    The setting is process-wide; it is restored afterwards. regen-mj reads MuJoCo's warning
    counters instead (`WarningWatch`) and reports them as a `SimulationError`.
    """
    config_type = getattr(mujoco, "MjLogConfig", None)
    if config_type is None:  # older MuJoCo: no log configuration from Python
        yield
        return
    saved = config_type.get()
    quiet = config_type.get()
    quiet.logto_file = False
    quiet.logto_console = False
    quiet.set()
    try:
        yield
    finally:
        saved.set()


class WarningWatch:
    """Reads a stepper's MuJoCo warning counters after each block; raises on any new warning."""

    def __init__(self, counts) -> None:
        self._counts = counts  # () -> (nsim, mjNWARNING) int array
        self._seen = np.array(counts(), dtype=np.int64)

    def check(self, t_start: float, t_end: float, describe_state, advice: str) -> None:
        """SimulationError if any counter rose since the last call.

        ``describe_state(sim)`` gives the state of simulation ``sim`` as text; ``advice`` says what
        to change. Times [s] bound the block in which the warning came."""
        now = np.array(self._counts(), dtype=np.int64)
        risen = now > self._seen
        if not risen.any():
            return
        sims, kinds = np.nonzero(risen)
        sim, kind = int(sims[0]), int(kinds[0])
        nsim = now.shape[0]
        which = "" if nsim == 1 else f" in simulation {sim} ({len(set(sims.tolist()))} of {nsim} affected)"
        raise SimulationError(
            f"MuJoCo warned{which} between t = {t_start:.6g} and {t_end:.6g} s: "
            f"{WARNING_TEXT.get(kind, f'warning {kind}')} (MuJoCo then resets what it found, so the "
            f"numbers after it would be meaningless); state at t = {t_start:.6g} s: {describe_state(sim)}; {advice}")


def describe_values(names: Sequence[str], values: np.ndarray, unit: str) -> str:
    """``name = value unit`` pairs, comma-separated."""
    return ", ".join(f"{n} = {float(v):.6g} {unit}" for n, v in zip(names, values))
