"""Sensors between the engine's state and a controller: noise, bias, sample rate and latency.

`Sensed(controller, SensorSpec(...))` is a controller that hands ``controller`` what a car's
sensors would report instead of the simulator's exact state. Per step k, every channel c of the
`regen_mj.control.Observation` goes through

    sampled     r_c(s(k)),            s(k) = m floor(k / m): sampled every m steps, held between
    measured    r_c(s(k)) + bias_c + std_c n_c(s(k))       n: standard normal, one draw a sample
    seen        measured(k - L)       L latency steps (before the first: the first measurement)

with ``m = 1 / (sample_rate dt)`` and ``L = latency / dt``, both whole numbers of steps. Noise and
bias apply to the measured channels (`MEASURED`: accelerometers, the deflection sensor and what is
derived from them); the privileged channels (body position and road height, which only a
simulator knows) are sampled and delayed like the rest, but not corrupted. The clock
(``observation.time``) and the road map (``road_ahead``) are not delayed. The semi-active layer
reads the sensed suspension deflection and velocity, as a car's controller would; the ELEMRD still
acts on the true state, so its guarantees (0 <= I <= I_max, and Fa v >= 0 with the Bingham MR law)
hold with any sensor.

Determinism: the noise comes from ``seed``. A scalar seed gives one noise sequence, shared by every
simulation of a batch (common random numbers, as common roads); a sequence of nsim seeds gives
simulation i its own, equal to a single run with ``seed=seeds[i]``. With no noise, no bias, no
sample rate and no latency the controller sees the engine's arrays unchanged (bit for bit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from .control import Controller, Observation
from .errors import ParameterError
from .validate import MAX_SEED

MEASURED = ("body_acceleration", "wheel_acceleration", "suspension_deflection",
            "suspension_velocity", "body_velocity")
"""Channels a car measures: body and wheel accelerometers [m/s^2], deflection sensor [m], the
deflection rate [m/s] and the body velocity [m/s]. Each gets its own independent white noise per
sample: a simplification. A rate differentiated from the deflection sensor would carry noise
correlated with the deflection's (about sqrt(2) sigma_x / dt), and a velocity integrated from a
noisy, biased accelerometer a random walk and drift (in practice a leaky integrator); neither is
modelled, so the velocity channels' errors are understated (docs/control.md)."""

PRIVILEGED = ("body_position", "road_height")
CHANNELS = MEASURED + PRIVILEGED
NOISE_BLOCK = 4096  # steps of noise drawn at a time per stream


def _finite(name: str, value: Any, *, low: float = -math.inf) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and number >= low):
        bound = "finite" if math.isinf(low) else f">= {low:g} and finite"
        raise ParameterError(f"{name} = {value!r}: accepted is a number {bound}")
    return number


def _channels(kind: str, values: Mapping[str, Any], low: float) -> dict[str, float]:
    if not isinstance(values, Mapping):
        raise ParameterError(f"sensor {kind} = {values!r}: accepted is a mapping channel -> value")
    out = {}
    for channel, value in values.items():
        if channel not in MEASURED:
            raise ParameterError(f"sensor {kind} channel {channel!r}: accepted are {', '.join(MEASURED)}")
        out[channel] = _finite(f"sensor {kind} {channel}", value, low=low)
    return out


def whole_steps(name: str, seconds: float, dt: float) -> int:
    """``seconds / dt`` as a whole number of steps; ParameterError if it is not one (1e-9)."""
    steps = seconds / dt
    nearest = round(steps)
    if abs(steps - nearest) > 1e-9 * max(1.0, abs(steps)):
        raise ParameterError(f"{name} = {seconds!r} s: accepted is a whole number of steps "
                             f"(dt = {dt!r} s), for example {max(nearest, 1) * dt!r} s")
    return int(nearest)


@dataclass(frozen=True)
class SensorSpec:
    """What the sensors do (module docstring). Units of each channel: `MEASURED`.

    noise : channel -> standard deviation of white Gaussian noise per sample, >= 0.
    bias : channel -> constant offset.
    sample_rate : [Hz] or None (every step); its period must be a whole number of steps.
    latency : [s] >= 0, a whole number of steps.
    seed : int >= 0 or a sequence of one per simulation.
    """

    noise: Mapping[str, float] = field(default_factory=dict)
    bias: Mapping[str, float] = field(default_factory=dict)
    sample_rate: float | None = None
    latency: float = 0.0
    seed: int | Sequence[int] = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise", _channels("noise", self.noise, 0.0))
        object.__setattr__(self, "bias", _channels("bias", self.bias, -math.inf))
        if self.sample_rate is not None:
            rate = _finite("sensor sample_rate", self.sample_rate, low=0.0)
            if rate <= 0:
                raise ParameterError(f"sensor sample_rate = {self.sample_rate!r} Hz: accepted is > 0")
            object.__setattr__(self, "sample_rate", rate)
        object.__setattr__(self, "latency", _finite("sensor latency", self.latency, low=0.0))
        seeds = np.atleast_1d(np.asarray(self.seed))
        if (seeds.ndim != 1 or seeds.size == 0 or not np.issubdtype(seeds.dtype, np.integer)
                or np.any(seeds < 0) or any(int(s) > MAX_SEED for s in seeds.ravel())):
            raise ParameterError(f"sensor seed = {self.seed!r}: accepted is an integer from 0 to {MAX_SEED} "
                                 "or a sequence of them (one per simulation)")

    @property
    def is_exact(self) -> bool:
        """True if the controller sees the state unchanged (nothing to model)."""
        return (not any(self.noise.values()) and not any(self.bias.values())
                and self.sample_rate is None and self.latency == 0.0)

    def describe(self) -> dict[str, Any]:
        seed = np.asarray(self.seed)
        return {"noise": dict(self.noise), "bias": dict(self.bias), "sample_rate": self.sample_rate,
                "latency": self.latency, "seed": seed.tolist()}


class Sensed:
    """``controller`` fed through `SensorSpec` sensors; itself a controller (same ``output``).

    Only ``damping`` is read through from the wrapped controller; its gains are not (a sensed
    LQR is no longer the linear state feedback `regen_mj.response` computes exactly)."""

    def __init__(self, controller: Controller, spec: SensorSpec | None = None):
        from .validate import controller as check_controller

        check_controller(controller)
        self.controller = controller
        self.spec = spec if spec is not None else SensorSpec()
        if not isinstance(self.spec, SensorSpec):
            raise ParameterError(f"spec = {spec!r}: accepted is a regen_mj.sensors.SensorSpec")
        self.output = controller.output
        self._step = 0

    @property
    def damping(self) -> Any:
        """The wrapped passive damper's coefficient (the engine's timestep check reads it)."""
        return getattr(self.controller, "damping", None)

    def reset(self, nsim: int, dt: float) -> None:
        self.controller.reset(nsim, dt)
        spec = self.spec
        if spec.sample_rate is not None and spec.sample_rate * dt > 1.0 + 1e-9:
            raise ParameterError(f"sensor sample_rate = {spec.sample_rate!r} Hz: accepted is at "
                                 f"most the step rate 1 / dt = {1.0 / dt:g} Hz")
        self._every = 1 if spec.sample_rate is None else whole_steps(
            "sensor sample period 1 / sample_rate", 1.0 / spec.sample_rate, dt)
        self._lag = whole_steps("sensor latency", spec.latency, dt)
        seeds = np.atleast_1d(np.asarray(spec.seed)).astype(np.int64)
        if seeds.size not in (1, nsim):
            raise ParameterError(f"sensor seed has {seeds.size} values; need one or {nsim} (one per simulation)")
        self._shared_noise = seeds.size == 1
        self._noisy = [c for c in MEASURED if spec.noise.get(c, 0.0) != 0.0]
        self._std = np.array([spec.noise[c] for c in self._noisy])[:, None]
        self._rngs = [np.random.default_rng(int(s)) for s in seeds]
        self._noise = np.zeros((0, len(self._noisy), 1))
        self._block = -1  # the block of steps self._noise holds
        self._ring: np.ndarray | None = None
        self._sensed: Observation | None = None
        self._step = 0
        self.nsim, self.dt = nsim, dt

    def _noise_at(self, step: int) -> np.ndarray:
        """(nnoisy, nsim or 1) standard normal draws of ``step`` (drawn in blocks per stream)."""
        block = step // NOISE_BLOCK
        while self._block < block:  # every block is drawn, in order, used or not (determinism)
            shape = (NOISE_BLOCK, len(self._noisy))
            self._noise = np.stack([rng.standard_normal(shape) for rng in self._rngs], axis=2)
            self._block += 1
        return self._noise[step % NOISE_BLOCK]

    def _fields(self, observation: Observation) -> list[str]:
        return [c for c in CHANNELS if getattr(observation, c) is not None]

    def __call__(self, observation: Observation) -> np.ndarray:
        if self.spec.is_exact:
            return self.controller(observation)
        step, spec = self._step, self.spec
        self._step += 1
        if self._sensed is None:
            names = self._fields(observation)
            nsim = len(observation.suspension_velocity)
            self._names = names
            self._ring = np.zeros((self._lag + 1, len(names), nsim))
            self._bias = np.array([spec.bias.get(c, 0.0) for c in names])[:, None]
            self._noise_rows = [names.index(c) for c in self._noisy if c in names]
            self._noise_cols = [i for i, c in enumerate(self._noisy) if c in names]
            self._seen = np.zeros((len(names), nsim))
            self._held = np.zeros((len(names), nsim))
            self._sensed = Observation(**{c: self._seen[i] for i, c in enumerate(names)},
                                       **{c: None for c in CHANNELS if c not in names},
                                       road_ahead=observation.road_ahead)
        if step % self._every == 0:  # a new sample: read, bias, noise
            held = self._held
            for i, c in enumerate(self._names):
                held[i] = getattr(observation, c)
            if spec.bias:
                held += self._bias
            if self._noise_rows:
                noise = self._noise_at(step)
                held[self._noise_rows] += self._std[self._noise_cols] * noise[self._noise_cols]
        ring = self._ring
        ring[step % (self._lag + 1)] = self._held
        seen = 0 if step < self._lag else (step - self._lag) % (self._lag + 1)
        self._seen[:] = ring[seen]
        sensed = self._sensed
        sensed.time = observation.time
        sensed.road_ahead = observation.road_ahead
        return self.controller(sensed)

    def describe(self) -> dict[str, Any]:
        out = dict(self.controller.describe())
        out["sensors"] = self.spec.describe()
        return out


# -- the command line ------------------------------------------------------------------------------
def _channel_values(text: str, option: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in str(text).split(","))):
        channel, sep, value = item.partition("=")
        if not sep:
            raise ParameterError(f"{option} {text!r}: accepted is CHANNEL=VALUE[,CHANNEL=VALUE...] "
                                 f"with CHANNEL one of {', '.join(MEASURED)}")
        try:
            out[channel.strip()] = float(value)
        except ValueError:
            raise ParameterError(f"{option} {item!r}: {value!r} is not a number") from None
    return out


def add_sensor_options(parser) -> None:
    """The --sensor-* options of `run`, `view` and `response` (docs/control.md, "Sensors")."""
    parser.add_argument("--sensor-noise", metavar="CH=STD[,...]", default=None,
                        help="white sensor noise per sample, standard deviation in the channel's unit; "
                             f"channels {', '.join(MEASURED)}")
    parser.add_argument("--sensor-bias", metavar="CH=B[,...]", default=None, help="constant sensor offsets")
    parser.add_argument("--sensor-rate", metavar="HZ", type=float, default=None,
                        help="sample rate with zero-order hold (default: every physics step)")
    parser.add_argument("--sensor-latency", metavar="S", type=float, default=None,
                        help="measurement delay [s], a whole number of steps (default 0)")
    parser.add_argument("--sensor-seed", metavar="N", type=int, default=None,
                        help="seed of the sensor noise (default: the road --seed)")


def sensor_spec(args) -> SensorSpec | None:
    """The `SensorSpec` the --sensor-* options ask for, None if none is given."""
    given = {key: getattr(args, key, None) for key in ("sensor_noise", "sensor_bias", "sensor_rate",
                                                       "sensor_latency", "sensor_seed")}
    if all(value is None for value in given.values()):
        return None
    seed = given["sensor_seed"] if given["sensor_seed"] is not None else getattr(args, "seed", 0) or 0
    return SensorSpec(noise=_channel_values(given["sensor_noise"] or "", "--sensor-noise"),
                      bias=_channel_values(given["sensor_bias"] or "", "--sensor-bias"),
                      sample_rate=given["sensor_rate"], latency=given["sensor_latency"] or 0.0,
                      seed=seed)


def apply_sensor_options(args, controller: Controller) -> Controller:
    """``controller`` behind the sensors the --sensor-* options ask for (unchanged without them)."""
    spec = sensor_spec(args)
    if spec is None:
        return controller
    duration = getattr(args, "duration", None)
    if isinstance(duration, (int, float)) and duration > 0:  # a controller that never gets a sample
        if spec.latency >= duration:
            raise ParameterError(f"--sensor-latency {spec.latency!r} s: accepted is less than the run's --duration "
                                 f"({duration:g} s); the controller would never get a measurement")
        if spec.sample_rate is not None and 1.0 / spec.sample_rate >= duration:
            raise ParameterError(f"--sensor-rate {spec.sample_rate!r} Hz: its period {1.0 / spec.sample_rate:g} s is "
                                 f"not shorter than the run's --duration ({duration:g} s); accepted is a rate above "
                                 f"{1.0 / duration:g} Hz")
    return Sensed(controller, spec)
