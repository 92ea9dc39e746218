"""Frequency response of the quarter car: transmissibilities per unit road displacement.

Three quantities, each per unit road height zr [m] at the contact patch, against frequency f [Hz]:
``body_acceleration`` zs''/zr [(m/s^2)/m], ``suspension_travel`` (zs - zt)/zr [m/m] and
``tire_load`` Kt (zt - zr)/zr [N/m].

Three routes:

- **exact**, for a law that is a linear state feedback ``F = -K X`` on the paper's state
  X = [zs', zt', zs - zt, zt - zr] (`regen_mj.analysis.state_space`): the passive damper
  (K = [-c, c, 0, 0]) and the *unclipped* LQR (its gain K; what ``--active`` runs). With the road
  velocity w = zr' = s zr, ``X = (s I - A + B K)^-1 G s zr``.
- **h1**, estimated from simulation for any law: the car drives a road whose vertical velocity is
  white (ISO 8608 class, cutoff n1 = 0), and ``H1 = G_uy / G_uu`` (Welch, Hann windows, 50 %
  overlap; scipy.signal.csd / welch) with u the sampled road velocity ``(zr_k - zr_{k-1}) / dt``
  (a flat input spectrum, so no leakage from the road height's 1/f^2 spectrum), turned into a
  response to zr by the exact factor of that difference, ``(1 - exp(-j w dt)) / dt``. For a
  nonlinear law (clipping, the MR yield force) this is the best linear approximation at that road
  level, and the coherence says how much of the output it explains. The normalised random error
  of |H1| is ``sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d))`` (Bendat and Piersol, Random Data,
  eq. 9.90) with n_d the number of non-overlapping segments in the record (conservative for
  50 % overlap).
- **sine**, stepped sines for amplitude dependence (`stepped_sine_response`): one run a
  frequency on a sinusoidal road of a given amplitude; the fitted fundamental over the road's
  (the describing function of a nonlinear law at that amplitude).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal

from .analysis import modal_frequencies, state_space
from .control import Controller
from .errors import ParameterError
from .params import QuarterCarParams, VehicleParams, default_vehicle

QUANTITIES = ("body_acceleration", "suspension_travel", "tire_load")
UNITS = {"body_acceleration": "(m/s^2)/m", "suspension_travel": "m/m", "tire_load": "N/m"}
LABELS = {"body_acceleration": "body acceleration zs''/zr", "suspension_travel": "suspension travel (zs - zt)/zr",
          "tire_load": "dynamic tire load Kt (zt - zr)/zr"}
# The logged signal each quantity is estimated from (regen_mj.rollout.LOG_SIGNALS).
_SIGNALS = {"body_acceleration": "body_acceleration", "suspension_travel": "suspension_deflection",
            "tire_load": "dynamic_tire_load"}


@dataclass
class Response:
    """Transmissibilities of one law: ``values[q]`` complex, (nf,), per unit road height.

    For an estimate, ``coherence[q]`` (nf,) in [0, 1] and ``error[q]`` (nf,) the normalised random
    error of |H1| (one standard deviation, relative)."""

    method: str  # "exact" or "h1"
    frequency: np.ndarray  # (nf,) [Hz]
    values: dict[str, np.ndarray]
    modes_hz: list[float]  # undamped body and wheel-hop frequencies of the car [Hz]
    label: str = ""
    coherence: dict[str, np.ndarray] = field(default_factory=dict)
    error: dict[str, np.ndarray] = field(default_factory=dict)
    details: dict[str, Any] = field(default_factory=dict)

    def magnitude(self, quantity: str) -> np.ndarray:
        return np.abs(self.values[quantity])

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: frequency, and per quantity its magnitude, phase [deg] (and coherence, error)."""
        out: dict[str, Any] = {"method": self.method, "label": self.label, "frequency_hz": self.frequency.tolist(),
                               "modes_hz": list(self.modes_hz), "units": dict(UNITS), **self.details}
        for q in QUANTITIES:
            entry = {"magnitude": np.abs(self.values[q]).tolist(),
                     "phase_deg": np.degrees(np.angle(self.values[q])).tolist()}
            if q in self.coherence:
                entry["coherence"] = self.coherence[q].tolist()
                entry["relative_error"] = self.error[q].tolist()
            out[q] = entry
        return out


def linear_gain(controller: Controller) -> np.ndarray | None:
    """K (4,) of ``F = -K X`` for a law that is a linear state feedback, else None.

    Passive damper: K = [-c, c, 0, 0] [N s/m]. LQR (any weights, one gain): its gain, the
    unclipped law (the semi-active layer's clipping is not linear)."""
    from regen_mj.controllers import PassiveDamper

    if isinstance(controller, PassiveDamper) and np.ndim(controller.damping) == 0:
        c = float(controller.damping)
        return np.array([-c, c, 0.0, 0.0])
    gain = getattr(controller, "gain", None)
    if getattr(controller, "name", "").startswith("lqr") and gain is not None and np.shape(gain) == (4, 1):
        return np.asarray(gain, dtype=float)[:, 0].copy()
    return None


def exact_response(car: QuarterCarParams, gain: np.ndarray, frequency: np.ndarray, *,
                   label: str = "") -> Response:
    """Exact transmissibilities of the linear law ``F = -K X`` at ``frequency`` [Hz] (nf,).

    Raises ParameterError if the closed loop ``A - B K`` is not asymptotically stable."""
    k = np.asarray(gain, dtype=float).reshape(1, 4)
    ss = state_space(car)
    a_cl = ss.A - ss.B @ k
    if not np.all(np.linalg.eigvals(a_cl).real < 0):
        raise ParameterError(f"gain K = {k[0].tolist()}: the closed loop is not asymptotically stable")
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    s = 2j * math.pi * f
    x = np.linalg.solve(s[:, None, None] * np.eye(4) - a_cl, np.broadcast_to(ss.G, (len(f), 4, 1)))[..., 0]
    x = x * s[:, None]  # per unit road height: w = s zr
    acc_row = ss.C[0] - ss.D[0, 0] * k[0]  # zs'' = C0 X + D0 F, F = -K X
    values = {
        "body_acceleration": x @ acc_row,
        "suspension_travel": x[:, 2],
        "tire_load": car.tire_stiffness * x[:, 3],
    }
    return Response(method="exact", frequency=f, values=values, modes_hz=modal_frequencies(car).tolist(),
                    label=label, details={"gain": k[0].tolist()})


def estimate_response(
    controller: Controller,
    vehicle: VehicleParams | None = None,
    *,
    road_class: str = "C",
    speed: float = 20.0,
    duration: float = 200.0,
    warmup: float = 5.0,
    dt: float = 5e-4,
    seed: int = 0,
    segment_seconds: float = 20.0,
    label: str = "",
) -> Response:
    """H1 estimate of the transmissibilities of any law from one simulated run.

    The road: ISO 8608 ``road_class`` with cutoff n1 = 0 (white vertical velocity) at ``speed``
    [m/s]; ``duration`` [s] simulated, the first ``warmup`` [s] dropped; Welch segments of
    ``segment_seconds`` [s] (resolution 1 / segment_seconds Hz). Frequencies from 1/segment to
    the Nyquist frequency are returned.
    """
    from .road import RoadSpec
    from .engine import run
    from .rollout import RunConfig

    vehicle = vehicle or default_vehicle()
    if not (math.isfinite(segment_seconds) and segment_seconds > 0):
        raise ParameterError(f"segment_seconds = {segment_seconds!r}: accepted range is a finite number > 0 [s]")
    if duration - warmup < 2 * segment_seconds:
        raise ParameterError(
            f"duration = {duration!r} s: accepted range is >= warmup + 2 segments ({warmup + 2 * segment_seconds:g} s)")
    config = RunConfig(speed=speed, duration=duration, dt=dt, warmup=warmup, seed=seed,
                       road=RoadSpec(road_class=road_class, cutoff_spatial_frequency=0.0))
    result = run(controller, config, vehicle, record=True)
    k0 = int(math.ceil(warmup / dt - 1e-9))
    outputs = {q: result.log[_SIGNALS[q]][:, 0] for q in QUANTITIES}
    f, values, coherence, error, n_d = h1_from_record(result.log["road_height"][:, 0], outputs, dt,
                                                      first=k0, segment_seconds=segment_seconds)
    return Response(method="h1", frequency=f, values=values, modes_hz=modal_frequencies(vehicle.car).tolist(),
                    label=label, coherence=coherence, error=error,
                    details={"road_class": road_class, "speed": speed, "duration": duration, "warmup": warmup,
                             "dt": dt, "seed": seed, "segment_seconds": segment_seconds, "segments": n_d,
                             "controller": controller.describe()})


def h1_from_record(road: np.ndarray, outputs: dict[str, np.ndarray], dt: float, *, first: int = 0,
                   segment_seconds: float = 20.0):
    """H1 per unit road height from sampled records: ``road`` (n,) [m] and ``outputs`` name -> (n,),
    all at the same instants, every ``dt`` [s]; samples before ``first`` are dropped.

    Returns (frequency (nf,) [Hz] without 0, values, coherence, relative error (dicts of (nf,)),
    n_d the number of non-overlapping segments)."""
    first = max(int(first), 1)
    u = np.diff(road)[first - 1:] / dt  # u_k = (zr_k - zr_{k-1}) / dt, k >= first, beside y_k
    nperseg = int(round(segment_seconds / dt))
    if len(u) < 2 * nperseg:
        raise ParameterError(f"record of {len(u) * dt:g} s: accepted are records of at least 2 segments "
                             f"({2 * segment_seconds:g} s)")
    fs = 1.0 / dt
    f, guu = signal.welch(u, fs=fs, nperseg=nperseg, detrend=False)
    keep = f > 0
    f, guu = f[keep], guu[keep]
    difference = (1.0 - np.exp(-2j * math.pi * f * dt)) / dt  # zr -> u of the sampled road
    n_d = len(u) // nperseg
    values, coherence, error = {}, {}, {}
    for q, y in outputs.items():
        y = np.asarray(y, dtype=float)[first:]
        _, guy = signal.csd(u, y, fs=fs, nperseg=nperseg, detrend=False)
        _, gyy = signal.welch(y, fs=fs, nperseg=nperseg, detrend=False)
        guy, gyy = guy[keep], gyy[keep]
        gamma2 = np.clip(np.abs(guy) ** 2 / (guu * gyy), 0.0, 1.0)
        values[q] = guy / guu * difference
        coherence[q] = gamma2
        with np.errstate(divide="ignore", invalid="ignore"):
            error[q] = np.where(gamma2 > 0, np.sqrt(1.0 - gamma2) / (np.sqrt(gamma2) * math.sqrt(2 * n_d)), np.inf)
    return f, values, coherence, error, n_d


def stepped_sine_response(
    controller: Controller,
    vehicle: VehicleParams | None = None,
    *,
    frequencies: np.ndarray | None = None,
    amplitude: float = 0.01,
    speed: float = 20.0,
    dt: float = 5e-4,
    settle: float = 4.0,
    periods: int = 8,
    label: str = "",
) -> Response:
    """Stepped-sine transmissibilities at road amplitude ``amplitude`` [m], one run a frequency.

    Each run drives a sinusoidal road ``zr = A sin(2 pi f t)`` (wavelength u / f), faded in over
    its first two periods (a raised-cosine envelope, so the road velocity starts at zero), waits
    ``settle`` [s] (at least the fade-in), then fits ``c + a cos + b sin`` at f by least squares to
    each output over ``periods`` whole periods. H = fitted phasor / A. For a linear law this is the
    exact transmissibility (up to the engine's discretisation); for a nonlinear law it is the
    describing function at that amplitude (the fundamental only; harmonics are not reported).
    ``frequencies`` [Hz] default: 16 log-spaced from 0.5 to 20 Hz.
    """
    from .road import RoadProfile
    from .engine import run
    from .rollout import RunConfig

    vehicle = vehicle or default_vehicle()
    freqs = np.geomspace(0.5, 20.0, 16) if frequencies is None else np.atleast_1d(np.asarray(frequencies, float))
    if not (np.all(np.isfinite(freqs)) and np.all(freqs > 0) and np.all(freqs < 0.1 / dt)):
        raise ParameterError(f"frequencies: accepted are finite values in (0, {0.1 / dt:g}) Hz (10 steps a period)")
    if not (math.isfinite(amplitude) and amplitude > 0):
        raise ParameterError(f"amplitude = {amplitude!r}: accepted range is a finite number > 0 [m]")
    if not (isinstance(periods, int) and periods >= 1):
        raise ParameterError(f"periods = {periods!r}: accepted range is an integer >= 1")
    values = {q: np.zeros(len(freqs), dtype=complex) for q in QUANTITIES}
    for i, f in enumerate(freqs):
        start = max(settle, 2.0 / f)
        duration = start + periods / f + 2 * dt
        config = RunConfig(speed=speed, duration=duration, dt=dt, warmup=start)
        x = np.arange(int(math.ceil((speed * duration + 5.0) / (speed * dt))) + 2) * speed * dt
        t = x / speed
        fade = np.where(t < 2.0 / f, 0.5 * (1.0 - np.cos(math.pi * f * t / 2.0)), 1.0)
        profile = RoadProfile(spacing=speed * dt, heights=amplitude * fade * np.sin(2 * math.pi * f * t))
        result = run(controller, config, vehicle, record=True, road=profile)
        k0 = int(math.ceil(start / dt - 1e-9))
        n = int(round(periods / (f * dt)))
        tk = result.time[k0:k0 + n]
        basis = np.column_stack([np.ones_like(tk), np.cos(2 * math.pi * f * tk), np.sin(2 * math.pi * f * tk)])
        for q in QUANTITIES:
            coef, *_ = np.linalg.lstsq(basis, result.log[_SIGNALS[q]][k0:k0 + n, 0], rcond=None)
            # y = a cos + b sin = Re[(a - j b) e^{j w t}], road = Re[-j A e^{j w t}]
            values[q][i] = (coef[1] - 1j * coef[2]) / (-1j * amplitude)
    return Response(method="sine", frequency=freqs, values=values, modes_hz=modal_frequencies(vehicle.car).tolist(),
                    label=label, details={"amplitude": amplitude, "speed": speed, "dt": dt, "settle": settle,
                                          "periods": periods, "controller": controller.describe()})


def plot_responses(responses: list[Response], path: str, *, fmin: float = 0.1, fmax: float = 50.0) -> str:
    """Log-log magnitude of the three transmissibilities (one panel each) with the body and
    wheel-hop modes marked; estimates drawn as points, their coherence in a strip below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    estimates = [r for r in responses if r.method == "h1"]
    rows = 2 if estimates else 1
    fig, axes = plt.subplots(rows, 3, figsize=(14, 4.6 if rows == 1 else 6.4), squeeze=False,
                             gridspec_kw={"height_ratios": [3, 1] if rows == 2 else [1]},
                             sharex=True, constrained_layout=True)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for col, q in enumerate(QUANTITIES):
        ax = axes[0, col]
        for i, r in enumerate(responses):
            inside = (r.frequency >= fmin) & (r.frequency <= fmax)
            colour = colours[i % len(colours)]
            if r.details.get("reference"):
                ax.loglog(r.frequency[inside], r.magnitude(q)[inside], "-", color="0.55", lw=1.0,
                          label=r.label or "reference")
            elif r.method == "exact":
                ax.loglog(r.frequency[inside], r.magnitude(q)[inside], "-", color=colour, lw=1.6,
                          label=r.label or "exact")
            elif r.method == "sine":
                ax.loglog(r.frequency[inside], r.magnitude(q)[inside], "o", ms=5, mfc="none", color=colour,
                          label=r.label or "stepped sine")
            else:
                ax.loglog(r.frequency[inside], r.magnitude(q)[inside], ".", ms=3, color=colour,
                          label=r.label or "H1 estimate")
                if rows == 2:
                    axes[1, col].semilogx(r.frequency[inside], r.coherence[q][inside], ".", ms=2, color=colour)
        modes = responses[0].modes_hz
        for ax_m in axes[:, col]:
            for fm in modes[:2]:
                ax_m.axvline(fm, color="0.4", ls="--", lw=0.8)
        for name, fm in zip(("body", "wheel hop"), modes):
            ax.text(fm * 1.05, 0.02, f"{name}\n{fm:.2f} Hz", transform=ax.get_xaxis_transform(), fontsize=7,
                    color="0.3")
        ax.set(title=LABELS[q], ylabel=f"|H| [{UNITS[q]}]")
        ax.grid(True, which="both", alpha=0.25)
        if col == 0:
            ax.legend(fontsize=7, loc="upper left")
        if rows == 2:
            axes[1, col].set(ylabel="coherence", ylim=(0, 1.05), xlabel="frequency [Hz]")
            axes[1, col].grid(True, which="both", alpha=0.25)
        else:
            ax.set_xlabel("frequency [Hz]")
        ax.set_xlim(fmin, fmax)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
