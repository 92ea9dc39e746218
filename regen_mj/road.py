"""ISO 8608 road roughness: classes, the one-sided PSD convention, profile generators, heightfield.

Convention. ISO 8608 gives a *one-sided* displacement PSD in spatial frequency n [cycles/m]:
``Gd(n) = Gd(n0) (n / n0)^-W`` with n0 = 0.1 /m and W = 2, so the vertical road velocity seen at
speed u has the flat one-sided PSD ``4 pi^2 Gd(n0) n0^2 u`` [m^2/s^2 / Hz] (paper eq. 20).

The paper's road filter (eq. 23), ``zr' = -2 pi n1 u zr + 2 pi n0 sqrt(Gd(n0) u) w(t)`` with
unit-intensity white noise w (E[w(t) w(s)] = delta(t - s)), has the two-sided PSD
``Gd(n0) n0^2 u / (f^2 + f0^2)``, i.e. a one-sided PSD of *twice* the ISO value. The ISO-consistent
form uses a noise intensity of 1/2 (or the gain divided by sqrt 2). ``RoadSpec.convention``
picks "iso" (default, matches ISO 8608 and is checked by Welch) or "paper" (the filter literally).

Profiles: ``generate_profile`` (filtered: the exact Ornstein-Uhlenbeck discretisation of that
filter in space; spectral: inverse FFT of the band-limited power law), ``target_psd`` and
``band_variance`` (what a realisation should show), ``hfield_data`` (a MuJoCo heightfield that
reproduces ``RoadProfile.height_at``). See docs/road.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.typing import ArrayLike
from scipy.signal import lfilter

from .params import ParameterError

CLASS_NAMES = ("A", "B", "C", "D", "E", "F", "G", "H")
REFERENCE_SPATIAL_FREQUENCY = 0.1  # n0 [1/m], ISO 8608
GENERATORS = ("filtered", "spectral")
CONVENTIONS = ("iso", "paper")
ROAD_MARGIN = 5.0  # road a run generates beyond its end [m] (`regen_mj.rollout.make_road_stream`)


@dataclass(frozen=True)
class RoadClass:
    """One ISO 8608 class: geometric-mean Gd(n0) and its class bounds [m^3]."""

    name: str
    gd_n0: float  # geometric mean of the bounds [m^3]
    lower: float  # lower class bound [m^3]
    upper: float  # upper class bound [m^3]


def road_class(name: str) -> RoadClass:
    """The ISO 8608 class ``name`` (A-H). Class A is 16e-6 m^3 and each class is 4x the last."""
    key = str(name).strip().upper()
    if key not in CLASS_NAMES:
        raise ParameterError(f"road class {name!r}: accepted are {', '.join(CLASS_NAMES)}")
    k = CLASS_NAMES.index(key)
    gd = 16e-6 * 4.0**k
    return RoadClass(name=key, gd_n0=gd, lower=gd / 2.0, upper=gd * 2.0)


@dataclass(frozen=True)
class RoadSpec:
    """How to generate a road profile. Lengths in m, spatial frequencies in cycles/m."""

    road_class: str = "C"
    generator: str = "filtered"  # "filtered" (paper eq. 23) or "spectral" (inverse FFT)
    convention: str = "iso"  # "iso" or "paper" (see module docstring)
    reference_spatial_frequency: float = REFERENCE_SPATIAL_FREQUENCY  # n0 [1/m]
    cutoff_spatial_frequency: float = 0.01  # n1 of the filter [1/m]; 0 = white road velocity
    waviness: float = 2.0  # W of the spectral generator
    band: tuple[float, float] = (0.011, 2.83)  # spectral generator's band [1/m] (ISO 8608 range)

    def __post_init__(self) -> None:
        road_class(self.road_class)  # validates the name
        object.__setattr__(self, "road_class", str(self.road_class).strip().upper())
        if self.generator not in GENERATORS:
            raise ParameterError(
                f"road generator {self.generator!r}: accepted are {', '.join(GENERATORS)}"
            )
        if self.convention not in CONVENTIONS:
            raise ParameterError(
                f"road convention {self.convention!r}: accepted are {', '.join(CONVENTIONS)}"
            )
        if not (self.reference_spatial_frequency > 0):
            raise ParameterError(
                f"RoadSpec.reference_spatial_frequency = {self.reference_spatial_frequency!r}: "
                "accepted range is > 0 1/m"
            )
        if not (self.cutoff_spatial_frequency >= 0 and math.isfinite(self.cutoff_spatial_frequency)):
            raise ParameterError(
                f"RoadSpec.cutoff_spatial_frequency = {self.cutoff_spatial_frequency!r}: "
                "accepted range is >= 0 1/m"
            )
        if not math.isfinite(self.waviness):
            raise ParameterError(
                f"RoadSpec.waviness = {self.waviness!r}: accepted range is a finite number"
            )
        lo, hi = self.band
        if not (0 < lo < hi and math.isfinite(hi)):
            raise ParameterError(f"RoadSpec.band = {self.band!r}: need 0 < low < high [1/m]")

    @property
    def gd_n0(self) -> float:
        """Gd(n0) of the class [m^3] (geometric mean, paper Table 6)."""
        return road_class(self.road_class).gd_n0

    @property
    def convention_factor(self) -> float:
        """Variance of the generated road relative to ISO 8608: 1 ("iso") or 2 ("paper")."""
        return 1.0 if self.convention == "iso" else 2.0

    def spatial_noise_intensity(self) -> float:
        """q [m^2/m] of the filter dz/dx = -2 pi n1 z + sqrt(q) xi(x), xi unit white noise.

        ISO: q = 2 pi^2 Gd(n0) n0^2; the paper's printed filter gives twice that.
        """
        n0 = self.reference_spatial_frequency
        return 2.0 * math.pi**2 * self.gd_n0 * n0**2 * self.convention_factor

    def velocity_noise_intensity(self, speed: float) -> float:
        """Intensity q_t [m^2/s] of the road's vertical-velocity white noise at ``speed`` [m/s].

        E[zr'(t) zr'(s)] = q_t delta(t - s) for n1 = 0; q_t = u q, one-sided PSD 2 q_t.
        """
        return speed * self.spatial_noise_intensity()


# --------------------------------------------------------------------------------------------
# Profiles
# --------------------------------------------------------------------------------------------

_HEIGHT_AT_SLACK = 1e-9  # fraction of a sample spacing that height_at tolerates past either end
ELEVATION_FLOOR = 1e-9  # [m] hfield elevation used for a flat road, so MuJoCo's size[2] > 0


def _positive_finite(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        v = math.nan
    if not (math.isfinite(v) and v > 0):
        raise ParameterError(f"{name} = {value!r}: accepted range is a finite number > 0")
    return v


@dataclass(frozen=True, eq=False)
class RoadProfile:
    """A road height profile z(x) sampled on a uniform grid.

    ``heights[k]`` [m] is the road height at ``x = start + k * spacing`` [m]. Between samples the
    road is linear (``height_at``), which is also how a MuJoCo heightfield interpolates the grid
    (see ``hfield_data``). The heights array is stored as a read-only float64 copy.
    """

    spacing: float  # dx [m]
    heights: np.ndarray  # (nx,) [m]
    start: float = 0.0  # x of the first sample [m]

    def __post_init__(self) -> None:
        object.__setattr__(self, "spacing", _positive_finite("RoadProfile.spacing", self.spacing))
        start = float(self.start)
        if not math.isfinite(start):
            raise ParameterError(
                f"RoadProfile.start = {self.start!r}: accepted range is a finite number"
            )
        object.__setattr__(self, "start", start)
        h = np.array(self.heights, dtype=np.float64, copy=True)
        if h.ndim != 1 or h.size < 2:
            raise ParameterError(
                f"RoadProfile.heights has shape {h.shape}: accepted is a 1-D array of >= 2 samples"
            )
        if not np.all(np.isfinite(h)):
            raise ParameterError(
                "RoadProfile.heights contains non-finite values: accepted are finite heights [m]"
            )
        h.setflags(write=False)
        object.__setattr__(self, "heights", h)

    @property
    def nx(self) -> int:
        """Number of samples."""
        return int(self.heights.size)

    @property
    def x(self) -> np.ndarray:
        """Sample positions [m], shape (nx,)."""
        return self.start + np.arange(self.nx, dtype=np.float64) * self.spacing

    @property
    def length(self) -> float:
        """Covered length (nx - 1) * spacing [m]."""
        return (self.nx - 1) * self.spacing

    @property
    def end(self) -> float:
        """x of the last sample, start + length [m]."""
        return self.start + self.length

    def height_at(self, x: ArrayLike) -> np.ndarray | float:
        """Road height [m] at ``x`` [m], linearly interpolated; any shape (a float for a scalar).

        Raises ParameterError if any x lies outside [start, start + length] (NaN counts as
        outside). Points within 1e-9 spacings of an end (floating-point round-off) are accepted.
        """
        xa = np.asarray(x, dtype=np.float64)
        lo, hi = self.start, self.end
        slack = _HEIGHT_AT_SLACK * self.spacing + 4.0 * float(np.spacing(max(abs(lo), abs(hi))))
        inside = (xa >= lo - slack) & (xa <= hi + slack)
        if not np.all(inside):
            bad = xa[~inside].ravel()[0] if xa.ndim else float(xa)
            raise ParameterError(
                f"road position x = {float(bad)!r} m: accepted range is [{lo!r}, {hi!r}] m"
            )
        out = np.interp(xa.ravel(), self.x, self.heights).reshape(xa.shape)
        return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------------------------
# Target spectra
# --------------------------------------------------------------------------------------------


def target_psd(spec: RoadSpec, n: ArrayLike) -> np.ndarray:
    """One-sided displacement PSD [m^3] (m^2 per cycles/m) that ``generate_profile`` aims at.

    "filtered": ``Gd(n0) n0^2 / (n^2 + n1^2) * factor``, exactly the PSD of the filter
    dz/dx = -2 pi n1 z + sqrt(q) xi (for n1 = 0 it is infinite at n = 0).
    "spectral": ``Gd(n0) (n / n0)^-W * factor`` for n in ``spec.band`` (inclusive), 0 outside.
    ``factor`` is ``spec.convention_factor``. ``n`` [cycles/m] may have any shape; n >= 0.
    """
    na = np.asarray(n, dtype=np.float64)
    if np.any(na < 0) or np.any(np.isnan(na)):
        raise ParameterError("target_psd: spatial frequencies n must be >= 0 cycles/m")
    n0 = spec.reference_spatial_frequency
    scale = spec.gd_n0 * spec.convention_factor
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if spec.generator == "filtered":
            n1 = spec.cutoff_spatial_frequency
            return scale * n0**2 / (na**2 + n1**2)
        lo, hi = spec.band
        inband = (na >= lo) & (na <= hi)
        safe = np.where(inband, na, n0)
        return np.where(inband, scale * (safe / n0) ** (-spec.waviness), 0.0)


def _power_law_integral(spec: RoadSpec, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Integral of Gd(n0) (n/n0)^-W * factor over [a, b] (0 < a <= b), vectorised, closed form."""
    n0 = spec.reference_spatial_frequency
    w = spec.waviness
    scale = spec.gd_n0 * spec.convention_factor * n0**w
    if w == 1.0:
        return scale * np.log(b / a)
    p = 1.0 - w
    return scale * (b**p - a**p) / p


def band_variance(spec: RoadSpec, low: float, high: float) -> float:
    """Integral of ``target_psd(spec, n)`` over [low, high] [m^2] (high may be inf).

    Closed form: "filtered" ``Gd n0^2 f / n1 (atan(high/n1) - atan(low/n1))`` (``1/low - 1/high``
    for n1 = 0, infinite for low = 0); "spectral" the power law over [low, high] clipped to the
    band (any W; W = 2 gives ``Gd n0^2 f (1/a - 1/b)``). ``band_variance(spec, 0, inf)`` is the
    variance of the road the generator produces (for "filtered" q / (4 pi n1)).
    """
    lo = float(low)
    hi = float(high)
    if not (lo >= 0 and not math.isnan(hi) and hi > lo):
        raise ParameterError(f"band_variance band ({low!r}, {high!r}): need 0 <= low < high [1/m]")
    if spec.generator == "filtered":
        n0 = spec.reference_spatial_frequency
        n1 = spec.cutoff_spatial_frequency
        c = spec.gd_n0 * spec.convention_factor * n0**2
        if n1 == 0.0:
            return math.inf if lo == 0.0 else c * (1.0 / lo - (0.0 if math.isinf(hi) else 1.0 / hi))
        return c / n1 * (math.atan(hi / n1) - math.atan(lo / n1))
    blo, bhi = spec.band
    a, b = max(lo, blo), min(hi, bhi)
    if b <= a:
        return 0.0
    return float(_power_law_integral(spec, np.float64(a), np.float64(b)))


# --------------------------------------------------------------------------------------------
# Generators
# --------------------------------------------------------------------------------------------


def _filtered_heights(spec: RoadSpec, nx: int, dx: float, rng: np.random.Generator) -> np.ndarray:
    q = spec.spatial_noise_intensity()
    n1 = spec.cutoff_spatial_frequency
    if n1 > 0:
        beta = 2.0 * math.pi * n1
        a = math.exp(-beta * dx)
        # (1 - a^2) / (2 beta) without cancellation for small beta dx
        var_step = q * (-math.expm1(-2.0 * beta * dx)) / (2.0 * beta)
        sd0 = math.sqrt(q / (2.0 * beta))  # stationary: q / (4 pi n1)
        z0 = sd0 * rng.standard_normal()
    else:
        a = 1.0
        var_step = q * dx
        z0 = 0.0
    drive = np.empty(nx, dtype=np.float64)
    drive[0] = z0
    drive[1:] = math.sqrt(var_step) * rng.standard_normal(nx - 1)
    # z[0] = z0, z[k] = a z[k-1] + drive[k]
    return lfilter([1.0], [1.0, -a], drive)


def _spectral_heights(spec: RoadSpec, nx: int, dx: float, rng: np.random.Generator) -> np.ndarray:
    n_fft = nx  # the profile is one period of the realisation: its variance is exact
    dn = 1.0 / (n_fft * dx)
    k = np.arange(n_fft // 2 + 1, dtype=np.float64)
    lo, hi = spec.band
    a = np.maximum((k - 0.5) * dn, lo)
    b = np.minimum((k + 0.5) * dn, hi)
    share = np.zeros_like(k)
    cell = b > a
    share[cell] = _power_law_integral(spec, a[cell], b[cell])  # variance carried by each bin
    share[0] = 0.0  # no DC
    if n_fft % 2 == 0:
        share[-1] = 0.0  # a Nyquist line cannot carry a random phase
    amplitude = np.sqrt(2.0 * share)  # A_k cos(2 pi n_k x + phi_k) has variance A_k^2 / 2
    phase = rng.uniform(0.0, 2.0 * math.pi, size=k.size)
    spectrum = 0.5 * n_fft * amplitude * np.exp(1j * phase)
    return scipy.fft.irfft(spectrum, n=n_fft)[:nx]


def generate_profile(
    spec: RoadSpec, length: float, spacing: float, rng: np.random.Generator
) -> RoadProfile:
    """A random road profile of ``spec`` covering [0, length] [m] with ``spacing`` [m].

    ``nx = ceil(length / spacing) + 1`` samples (a ratio within 1e-9 of an integer counts as
    that integer). ``rng`` drives every draw, so the same seed gives bit-identical heights.

    "filtered": the paper's first-order filter in space, ``dz/dx = -2 pi n1 z + sqrt(q) xi(x)``
    with ``q = spec.spatial_noise_intensity()`` and unit white noise xi, discretised exactly as
    an Ornstein-Uhlenbeck process: ``z[k+1] = a z[k] + sqrt(var_step) e[k]``,
    ``a = exp(-2 pi n1 dx)``, ``var_step = q (1 - a^2) / (4 pi n1)`` (a random walk with
    ``var_step = q dx`` for n1 = 0). It starts from the stationary law N(0, q / (4 pi n1)) when
    n1 > 0 and from 0 when n1 = 0. With x = u t this is exactly the paper's eq. 23,
    ``zr' = -2 pi n1 u zr + 2 pi n0 sqrt(Gd(n0) u) w(t)``, for convention "paper", and the same
    filter with its noise intensity halved for "iso". PSD: ``target_psd`` (up to the aliasing of
    the sampled process near 1 / (2 spacing)).

    "spectral": inverse FFT on the rfft grid of the nx samples (dn = 1 / (nx spacing)): bin k
    gets the deterministic amplitude sqrt(2 P_k) with P_k the integral of the band-limited power
    law ``Gd(n0) (n/n0)^-W * factor`` over its cell [(k - 1/2) dn, (k + 1/2) dn] (= Gd(n_k) dn
    for fine grids) and a uniform random phase; no DC or Nyquist line. The profile is one period
    of the realisation, so its variance equals ``band_variance(spec, *spec.band)`` to round-off
    provided nx * spacing >= 1 / (2 band low) (else the part of the band below dn / 2 is lost).
    Needs 1 / (2 spacing) >= band high.
    """
    length = _positive_finite("road length", length)
    dx = _positive_finite("road spacing", spacing)
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"road rng = {rng!r}: accepted is a numpy.random.Generator")
    ratio = length / dx
    steps = math.ceil(ratio - 1e-9)
    if steps < 1:
        steps = 1
    nx = steps + 1
    if spec.generator == "spectral":
        nyquist = 1.0 / (2.0 * dx)
        if nyquist < spec.band[1]:
            raise ParameterError(
                f"road spacing = {spacing!r} m resolves up to 1/(2 spacing) = {nyquist!r} 1/m, "
                f"below the spectral band's high end {spec.band[1]!r} 1/m: accepted range is "
                f"spacing <= {1.0 / (2.0 * spec.band[1])!r} m"
            )
        heights = _spectral_heights(spec, nx, dx, rng)
    else:
        heights = _filtered_heights(spec, nx, dx, rng)
    return RoadProfile(spacing=dx, heights=heights, start=0.0)


# --------------------------------------------------------------------------------------------
# Streamed roads: generated block by block, memory independent of the length
# --------------------------------------------------------------------------------------------

STREAM_CHUNK = 65536  # samples generated at a time by the filtered stream
TEMPORAL_BAND = (0.1, 100.0)  # [Hz] what the car responds to (body ~1 Hz, wheel hop ~11 Hz), at any speed
TILE_BINS_BELOW = 16.0  # a spectral tile is at least this many lowest-frequency periods long
TILE_MIN_SAMPLES = 4096
TILE_MAX_SAMPLES = 2**22  # 32 MB of float64 a tile; two tiles are alive at a time
DEFAULT_BAND = (0.011, 2.83)  # RoadSpec's default spectral band [1/m] (the ISO 8608 range)


def _sample_count(length: float, spacing: float) -> int:
    """``ceil(length / spacing) + 1`` samples (a ratio within 1e-9 of an integer counts as it)."""
    return max(math.ceil(length / spacing - 1e-9), 1) + 1


class RoadStream:
    """A road profile z(x) on a uniform grid, generated in pieces as it is read.

    The same interface as `RoadProfile` where the engine needs it (``spacing``, ``start``, ``nx``,
    ``end``, ``height_at``) plus ``samples(i0, i1)``, the heights of samples i0 <= k < i1 [m].
    Memory is independent of the length: a stream keeps only what it needs to regenerate any
    piece (random-number generator states, tile keys) and a cache of the pieces last read.
    ``profile()`` materialises the whole road as a `RoadProfile` (the same heights, bit for bit).
    """

    spacing: float
    start: float = 0.0
    nx: int

    @property
    def length(self) -> float:
        return (self.nx - 1) * self.spacing

    @property
    def end(self) -> float:
        return self.start + self.length

    def samples(self, i0: int, i1: int) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def profile(self) -> RoadProfile:
        """The whole road as a `RoadProfile` (memory proportional to the length)."""
        return RoadProfile(spacing=self.spacing, heights=self.samples(0, self.nx), start=self.start)

    def height_at(self, x: ArrayLike) -> np.ndarray | float:
        """Road height [m] at ``x`` [m], linear between samples, as `RoadProfile.height_at`."""
        xa = np.asarray(x, dtype=np.float64)
        lo, hi = self.start, self.end
        slack = _HEIGHT_AT_SLACK * self.spacing + 4.0 * float(np.spacing(max(abs(lo), abs(hi))))
        inside = (xa >= lo - slack) & (xa <= hi + slack)
        if not np.all(inside):
            bad = xa[~inside].ravel()[0] if xa.ndim else float(xa)
            raise ParameterError(f"road position x = {float(bad)!r} m: accepted range is [{lo!r}, {hi!r}] m")
        flat = xa.ravel()
        if flat.size == 0:
            return xa.copy()
        k = np.clip(np.floor((flat - lo) / self.spacing).astype(np.int64), 0, self.nx - 1)
        i0, i1 = int(k.min()), min(int(k.max()) + 2, self.nx)
        grid = lo + np.arange(i0, i1, dtype=np.float64) * self.spacing
        out = np.interp(flat, grid, self.samples(i0, i1)).reshape(xa.shape)
        return float(out) if out.ndim == 0 else out


def profile_samples(road, i0: int, i1: int) -> np.ndarray:
    """Heights of samples i0 <= k < i1 of a `RoadProfile` or a `RoadStream` [m]."""
    if isinstance(road, RoadStream):
        return road.samples(i0, i1)
    return road.heights[i0:i1]


class FilteredStream(RoadStream):
    """`generate_profile`'s "filtered" road, bit for bit, generated STREAM_CHUNK samples at a time.

    Construction makes one pass over the whole road (drawing every number, keeping none) and
    records the generator's state and the height at each chunk boundary; a chunk is then
    regenerated from its record on demand. The ``rng`` passed in ends in the same state as after
    `generate_profile`, so draws that follow (a second track) are the same too."""

    def __init__(self, spec: RoadSpec, nx: int, dx: float, rng: np.random.Generator):
        self.spec, self.spacing, self.nx, self.start = spec, float(dx), int(nx), 0.0
        q = spec.spatial_noise_intensity()
        n1 = spec.cutoff_spatial_frequency
        if n1 > 0:
            beta = 2.0 * math.pi * n1
            self._a = math.exp(-beta * dx)
            var_step = q * (-math.expm1(-2.0 * beta * dx)) / (2.0 * beta)
            self._sd0 = math.sqrt(q / (2.0 * beta))
        else:
            self._a, var_step, self._sd0 = 1.0, q * dx, None
        self._sd = math.sqrt(var_step)
        self._bit_generator = type(rng.bit_generator)
        self._records: list[tuple[dict, float]] = []  # (generator state, height before the chunk)
        self._cache: tuple[int, np.ndarray] | None = None
        previous = 0.0
        for c in range(0, self.nx, STREAM_CHUNK):
            self._records.append((rng.bit_generator.state, previous))
            previous = float(self._chunk(c // STREAM_CHUNK, rng, previous)[-1])

    def _chunk(self, c: int, rng: np.random.Generator, previous: float) -> np.ndarray:
        i0 = c * STREAM_CHUNK
        n = min(STREAM_CHUNK, self.nx - i0)
        drive = np.empty(n, dtype=np.float64)
        if c == 0:
            drive[0] = self._sd0 * rng.standard_normal() if self._sd0 is not None else 0.0
            drive[1:] = self._sd * rng.standard_normal(n - 1)
            return lfilter([1.0], [1.0, -self._a], drive)
        drive[:] = self._sd * rng.standard_normal(n)
        return lfilter([1.0], [1.0, -self._a], drive, zi=[self._a * previous])[0]

    def _get(self, c: int) -> np.ndarray:
        if self._cache is None or self._cache[0] != c:
            state, previous = self._records[c]
            bit_generator = self._bit_generator()
            bit_generator.state = state
            self._cache = (c, self._chunk(c, np.random.Generator(bit_generator), previous))
        return self._cache[1]

    def samples(self, i0: int, i1: int) -> np.ndarray:
        i0, i1 = max(int(i0), 0), min(int(i1), self.nx)
        parts = []
        for c in range(i0 // STREAM_CHUNK, (i1 - 1) // STREAM_CHUNK + 1 if i1 > i0 else 0):
            chunk = self._get(c)
            lo = max(i0 - c * STREAM_CHUNK, 0)
            hi = min(i1 - c * STREAM_CHUNK, len(chunk))
            parts.append(chunk[lo:hi])
        return np.concatenate(parts) if parts else np.zeros(0)


def speed_band(spec: RoadSpec, speed: float, spacing: float) -> tuple[float, float]:
    """The spectral band [1/m] a run at ``speed`` [m/s] draws, so that it covers TEMPORAL_BAND.

    The ISO 8608 range 0.011-2.83 /m maps to 0.22-57 Hz at 20 m/s but to 0.0011-0.28 Hz at
    0.1 m/s, below the car's modes (the body acceleration was 35 % low at 2 m/s, 98 % low at
    0.1 m/s). The default band is therefore widened to [min(0.011, f_lo / u), max(2.83, f_hi / u)]
    with (f_lo, f_hi) = TEMPORAL_BAND, the same power law beyond the ISO range. A band set by the
    caller is kept and must cover TEMPORAL_BAND at this speed. Either way the band's top must lie
    below the profile's Nyquist 1 / (2 spacing). ParameterError names what to change."""
    f_lo, f_hi = TEMPORAL_BAND
    lo, hi = spec.band
    if tuple(spec.band) == DEFAULT_BAND:
        lo, hi = min(lo, f_lo / speed), max(hi, f_hi / speed)
    elif not (lo * speed <= f_lo and hi * speed >= f_hi):
        raise ParameterError(
            f"RoadSpec.band = {spec.band!r} 1/m at speed {speed:g} m/s covers {lo * speed:.3g} to "
            f"{hi * speed:.3g} Hz: accepted is a band covering {f_lo:g} to {f_hi:g} Hz (the car's "
            f"modes), i.e. low <= {f_lo / speed:.4g} and high >= {f_hi / speed:.4g} 1/m, or the default band")
    nyquist = 1.0 / (2.0 * spacing)
    if hi > nyquist:
        raise ParameterError(
            f"road spacing = {spacing!r} m resolves up to 1/(2 spacing) = {nyquist:.4g} 1/m, below the "
            f"spectral band's top {hi:.4g} 1/m needed at {speed:g} m/s (to reach {f_hi:g} Hz): accepted "
            f"range is spacing <= {1.0 / (2.0 * hi):.4g} m")
    return lo, hi


def tile_samples(low: float, spacing: float) -> int:
    """Samples of a spectral tile: a power of two at least TILE_BINS_BELOW periods of ``low``
    [1/m] long (so that frequency is resolved), at most TILE_MAX_SAMPLES as long as that still
    holds 4 periods (else ParameterError)."""
    need = TILE_BINS_BELOW / (low * spacing)
    if need > TILE_MAX_SAMPLES:
        if 4.0 / (low * spacing) > TILE_MAX_SAMPLES:
            raise ParameterError(
                f"spectral road: resolving {low:.4g} 1/m at spacing {spacing:g} m needs tiles of "
                f"{need:.3g} samples: accepted are at most {TILE_MAX_SAMPLES} (a larger road spacing or dt)")
        return TILE_MAX_SAMPLES
    return max(TILE_MIN_SAMPLES, 1 << max(int(math.ceil(math.log2(need))), 0))


class TiledStream(RoadStream):
    """A spectral road made of independent periodic tiles, cross-faded.

    Tile k (``ntile`` samples, a power of two) is one period of a random-phase sum of sinusoids
    with deterministic amplitudes, exactly `generate_profile`'s "spectral" recipe on the tile's
    rfft grid (``draw(n, dx, rng)`` gives the tile, or the pair of tiles of two tracks). Tiles
    start every half tile and are weighted by ``sin(pi (j + 1/2) / ntile)``; with hop ntile / 2
    the squared weights of the two tiles over any sample add to 1, so the variance is the
    target's at every x and the PSD is the tile's line spectrum smoothed over about 2 / (ntile
    spacing) [1/m] (TILE_BINS_BELOW makes that small at the band's low end). Tile k draws from
    ``numpy.random.default_rng([key, k])`` with ``key`` drawn once from the run's rng: the same
    seed gives the same bits, and any tile can be regenerated alone. Not bit-identical to a
    whole-road `generate_profile` (whose period is the whole road), statistically the same."""

    def __init__(self, draw, nx: int, dx: float, ntile: int, rng: np.random.Generator | None, track: int = 0,
                 key: int | None = None):
        self._draw, self.spacing, self.nx, self.start = draw, float(dx), int(nx), 0.0
        self.ntile, self._hop, self._track = int(ntile), int(ntile) // 2, track
        self.key = int(rng.integers(0, 2**63)) if key is None else int(key)
        j = np.arange(self.ntile, dtype=np.float64)
        self._window = np.sin(math.pi * (j + 0.5) / self.ntile)
        self._cache: dict[int, np.ndarray] = {}

    def _tile(self, k: int) -> np.ndarray:
        if k not in self._cache:
            if len(self._cache) >= 3:
                self._cache.pop(min(self._cache))
            drawn = self._draw(self.ntile, self.spacing, np.random.default_rng([self.key, k]))
            tile = drawn[self._track] if isinstance(drawn, tuple) else drawn
            self._cache[k] = tile * self._window
        return self._cache[k]

    def samples(self, i0: int, i1: int) -> np.ndarray:
        i0, i1 = max(int(i0), 0), min(int(i1), self.nx)
        out = np.zeros(max(i1 - i0, 0))
        h = self._hop
        # Tile k covers samples [(k - 1) h, (k + 1) h).
        for k in range(i0 // h, (i1 - 1) // h + 2 if i1 > i0 else 0):
            lo, hi = max(i0, (k - 1) * h), min(i1, (k + 1) * h)
            if hi > lo:
                out[lo - i0:hi - i0] += self._tile(k)[lo - (k - 1) * h:hi - (k - 1) * h]
        return out


class FunctionStream(RoadStream):
    """A deterministic road ``function(x)`` [m] of sample positions x [m], evaluated per piece."""

    def __init__(self, function, nx: int, dx: float):
        self._function, self.spacing, self.nx, self.start = function, float(dx), int(nx), 0.0

    def samples(self, i0: int, i1: int) -> np.ndarray:
        i0, i1 = max(int(i0), 0), min(int(i1), self.nx)
        return self._function(np.arange(i0, max(i1, i0)) * self.spacing)


def _spectral_tile(spec: RoadSpec):
    def draw(n: int, dx: float, rng: np.random.Generator) -> np.ndarray:
        return _spectral_heights(spec, n, dx, rng)
    return draw


def road_stream(spec: RoadSpec, length: float, spacing: float, rng: np.random.Generator, *,
                speed: float | None = None) -> RoadStream:
    """The streamed road of ``spec`` on [0, length] [m] at ``spacing`` [m] (nx as `generate_profile`).

    "filtered": `FilteredStream`, bit for bit `generate_profile`'s road for the same rng.
    "spectral": `TiledStream` over the band `speed_band` gives at ``speed`` [m/s] (``spec.band``
    as it is when speed is None), statistically `generate_profile`'s road."""
    length = _positive_finite("road length", length)
    dx = _positive_finite("road spacing", spacing)
    if not isinstance(rng, np.random.Generator):
        raise ParameterError(f"road rng = {rng!r}: accepted is a numpy.random.Generator")
    nx = _sample_count(length, dx)
    if spec.generator == "filtered":
        return FilteredStream(spec, nx, dx, rng)
    band = speed_band(spec, float(speed), dx) if speed is not None else tuple(spec.band)
    if 1.0 / (2.0 * dx) < band[1]:
        raise ParameterError(
            f"road spacing = {spacing!r} m resolves up to 1/(2 spacing) = {1.0 / (2.0 * dx)!r} 1/m, "
            f"below the spectral band's high end {band[1]!r} 1/m: accepted range is "
            f"spacing <= {1.0 / (2.0 * band[1])!r} m")
    wide = RoadSpec(**{**{f: getattr(spec, f) for f in spec.__dataclass_fields__}, "band": band})
    return TiledStream(_spectral_tile(wide), nx, dx, tile_samples(_tile_low(band, speed), dx), rng)


def _tile_low(band: tuple[float, float], speed: float | None) -> float:
    """The lowest spatial frequency [1/m] a tile must resolve: the band's low end, or at a known
    speed the temporal band's low end f_lo / u if that is higher. Below it, content the car does
    not respond to (under f_lo = 0.1 Hz) is represented by a few bins only, or lost below half a
    bin: at 0.1 m/s the band 0.011-0.03 /m (0.001-0.003 Hz), so the road's displacement variance
    is lower there than the band integral, its slope and everything the car sees are not."""
    return band[0] if speed is None else max(band[0], TEMPORAL_BAND[0] / speed)


# --------------------------------------------------------------------------------------------
# MuJoCo heightfield
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class HFieldData:
    """A road profile laid out as a MuJoCo heightfield.

    ``data`` (nrow, ncol) float32 in [0, 1]: row index = y, column index = x (MuJoCo's layout,
    row-major, row 0 at -y), every row the same profile, column c at
    ``x = x_center - half_length + c * spacing``. A geom ``type="hfield"`` at
    ``pos = (x_center, 0, base)`` whose hfield has ``size = (half_length, half_width, elevation,
    base_thickness)`` (see ``size``) has its surface at ``base + data * elevation``. MuJoCo's
    surface is the grid's triangulation; as every row is the same, each triangle's height is
    linear in x alone, so the surface is the linear interpolation of the samples, like
    ``RoadProfile.height_at``.
    """

    data: np.ndarray  # (nrow, ncol) float32 in [0, 1]
    elevation: float  # max - min height [m] (ELEVATION_FLOOR for a flat road): hfield size[2]
    base: float  # min height [m]: geom z
    x_center: float  # geom x [m]
    half_length: float  # hfield size[0] [m]

    @property
    def nrow(self) -> int:
        return int(self.data.shape[0])

    @property
    def ncol(self) -> int:
        return int(self.data.shape[1])

    def size(self, half_width: float, base_thickness: float) -> tuple[float, float, float, float]:
        """MuJoCo hfield ``size`` = (radius_x, radius_y, elevation_z, base_z)."""
        hw = _positive_finite("hfield half_width", half_width)
        bt = _positive_finite("hfield base_thickness", base_thickness)
        return (self.half_length, hw, self.elevation, bt)

    def surface(self) -> np.ndarray:
        """Heights [m] the heightfield reproduces, base + data * elevation, shape (ncol,)."""
        return self.base + self.data[0].astype(np.float64) * self.elevation


def hfield_data(profile: RoadProfile, nrow: int = 2) -> HFieldData:
    """Normalise ``profile`` into MuJoCo heightfield data (see ``HFieldData``); nrow >= 2."""
    if isinstance(nrow, bool) or not isinstance(nrow, (int, np.integer)) or nrow < 2:
        raise ParameterError(f"hfield nrow = {nrow!r}: accepted range is an integer >= 2")
    h = profile.heights
    lo = float(h.min())
    span = float(h.max()) - lo
    elevation = span if span > ELEVATION_FLOOR else ELEVATION_FLOOR
    row = np.clip((h - lo) / elevation, 0.0, 1.0).astype(np.float32)
    data = np.repeat(row[None, :], int(nrow), axis=0)
    data.setflags(write=False)
    half = 0.5 * profile.length
    return HFieldData(
        data=data,
        elevation=elevation,
        base=lo,
        x_center=profile.start + half,
        half_length=half,
    )
