"""Exact theory of the linear quarter car: the reference the simulator is checked against.

Everything here is computed from the same `QuarterCarParams` and `RoadSpec` the simulator uses,
without simulating: the paper's state space (Wei et al. 2025, eq. 14-15), the closed-loop passive
car driven by the filtered-white-noise road (eq. 23), its exact stationary RMS responses from the
Lyapunov equation, the Zuo and Zhang road-input power invariant, and the undamped modes.

Sign conventions (DESIGN.md): ``ms zs'' = -Ks (zs - zt) - F`` and
``mt zt'' = Ks (zs - zt) - Kt (zt - zr) + F`` with F the damper force, ``v = zs' - zt'``; a passive
damper is ``F = c v``. SWS = zs - zt, DTL = Kt (zt - zr), SMA = zs''.

Road: ``zr' = -2 pi n1 u zr + sqrt(q_t) w(t)`` with w unit white noise and
``q_t = road.velocity_noise_intensity(u)`` (ISO 8608 one-sided convention, or twice that for the
paper's printed filter; see `regen_mj.road`). With n1 = 0 the road velocity zr' itself is white.
"""

from __future__ import annotations

import contextlib
import math
import numbers
import warnings
from dataclasses import dataclass
from typing import Iterator

import numpy as np
import scipy.linalg

from .params import ParameterError, QuarterCarParams
from .road import RoadSpec

OUTPUTS = ("sma", "sws", "dtl", "velocity")
"""Order of the output rows of `AugmentedSystem.C`."""


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.array(array, dtype=float)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class StateSpace:
    """The paper's open-loop quarter car, eq. 14-15: ``X' = A X + B U + G w``, ``Y = C X + D U``.

    X = [zs', zt', zs - zt, zt - zr] (shape 4), U = F [N] (shape 1), w = zr' [m/s] (shape 1),
    Y = [zs'' [m/s^2], zs - zt [m], zt - zr [m]] (shape 3). The arrays are read-only.

    Attributes
    ----------
    A : (4, 4) ndarray
    B : (4, 1) ndarray
    C : (3, 4) ndarray
    D : (3, 1) ndarray
    G : (4, 1) ndarray
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    G: np.ndarray


@dataclass(frozen=True, eq=False)
class AugmentedSystem:
    """The closed-loop passive car with its road: ``x' = A x + G xi``, ``y = C x``.

    xi is unit-intensity white noise (E[xi(t) xi(s)] = delta(t - s)); G already carries
    sqrt(q_t). States: [zs', zt', zs - zt, zt - zr] and, when n1 > 0, the road height zr as a
    fifth state. Output rows of C, in the order of `OUTPUTS`: SMA [m/s^2], SWS [m], DTL [N],
    relative velocity v [m/s]. None of them feeds the noise through directly.

    Attributes
    ----------
    A : (n, n) ndarray, n = 4 (n1 = 0) or 5 (n1 > 0)
    G : (n, 1) ndarray
    C : (4, n) ndarray
    """

    A: np.ndarray
    G: np.ndarray
    C: np.ndarray

    @property
    def n_states(self) -> int:
        return self.A.shape[0]


@dataclass(frozen=True)
class StationaryResult:
    """Exact stationary statistics of the linear passive quarter car on a random road."""

    sma_rms: float  # sprung-mass acceleration [m/s^2]
    dtl_rms: float  # dynamic tire load Kt (zt - zr) [N]
    sws_rms: float  # suspension deflection zs - zt [m]
    velocity_rms: float  # relative velocity zs' - zt' [m/s]
    power_dissipated_mean: float  # c E[v^2] [W]


def _check_damping(damping: float) -> float:
    if not (isinstance(damping, numbers.Real) and math.isfinite(damping) and damping >= 0):
        raise ParameterError(
            f"damping = {damping!r}: accepted range is a finite number >= 0 [N s/m]"
        )
    return float(damping)


def _check_speed(speed: float) -> float:
    if not (isinstance(speed, numbers.Real) and math.isfinite(speed) and speed > 0):
        raise ParameterError(f"speed = {speed!r}: accepted range is a finite number > 0 [m/s]")
    return float(speed)


@contextlib.contextmanager
def _solvable(car: QuarterCarParams) -> Iterator[None]:
    """Numerical trouble inside the block (numpy's overflow, scipy's warnings that the Lyapunov
    solution was perturbed or the integral did not converge, a negative variance) becomes one
    ParameterError naming the car's modes, instead of warnings followed by numbers or a traceback:
    a 1e12 N/m tire or a 1e-9 kg body leaves the range the double-precision theory solves."""
    try:
        with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"), \
                warnings.catch_warnings():
            warnings.simplefilter("error", RuntimeWarning)  # numpy's, scipy's LinAlgWarning
            warnings.simplefilter("error", UserWarning)  # scipy's IntegrationWarning
            yield
    except ParameterError:
        raise
    except (ArithmeticError, RuntimeWarning, UserWarning, ValueError, np.linalg.LinAlgError) as exc:
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                modes = " and ".join(f"{f:.4g}" for f in modal_frequencies(car)) + " Hz"
        except Exception:
            modes = "not computable"
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ParameterError(
            f"the quarter car (sprung_mass {car.sprung_mass:g} kg, unsprung_mass {car.unsprung_mass:g} kg, "
            f"spring_stiffness {car.spring_stiffness:g} N/m, tire_stiffness {car.tire_stiffness:g} N/m; "
            f"modes {modes}) is beyond what the linear theory solves in double precision ({reason}); "
            "accepted is a car whose stationary solution is finite and well conditioned (the default "
            "car: modes 1.1 and 11.8 Hz)") from None


def _checked_variance(var: np.ndarray) -> np.ndarray:
    if not (np.all(np.isfinite(var)) and np.all(var >= 0)):
        raise FloatingPointError(f"variances {np.asarray(var).tolist()} are not finite numbers >= 0")
    return var


def state_space(car: QuarterCarParams) -> StateSpace:
    """The paper's matrices (eq. 15), signs derived from the equations of motion above.

    The printed matrices in the paper's text lost their minus signs; these are
    ``A = [[0, 0, -Ks/ms, 0], [0, 0, Ks/mt, -Kt/mt], [1, -1, 0, 0], [0, 1, 0, 0]]``,
    ``B = [-1/ms, 1/mt, 0, 0]^T``, ``G = [0, 0, 0, -1]^T``,
    ``C = [[0, 0, -Ks/ms, 0], [0, 0, 1, 0], [0, 0, 0, 1]]``, ``D = [-1/ms, 0, 0]^T``.
    """
    ms, mt = car.sprung_mass, car.unsprung_mass
    ks, kt = car.spring_stiffness, car.tire_stiffness
    a = [
        [0.0, 0.0, -ks / ms, 0.0],
        [0.0, 0.0, ks / mt, -kt / mt],
        [1.0, -1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
    ]
    b = [[-1.0 / ms], [1.0 / mt], [0.0], [0.0]]
    g = [[0.0], [0.0], [0.0], [-1.0]]
    c = [[0.0, 0.0, -ks / ms, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    d = [[-1.0 / ms], [0.0], [0.0]]
    return StateSpace(A=_frozen(a), B=_frozen(b), C=_frozen(c), D=_frozen(d), G=_frozen(g))


def road_augmented(
    car: QuarterCarParams, damping: float, road: RoadSpec, speed: float
) -> AugmentedSystem:
    """Close the loop with a passive damper ``U = c (X1 - X2)`` and append the road filter.

    Parameters
    ----------
    car : QuarterCarParams
    damping : float
        c [N s/m], >= 0.
    road : RoadSpec
        Its class, convention and cutoff n1 [1/m] set the filter.
    speed : float
        u [m/s], > 0.

    Returns
    -------
    AugmentedSystem
        For n1 > 0: 5 states, the road height zr obeying ``zr' = -2 pi n1 u zr + sqrt(q_t) xi``,
        so ``(zt - zr)' = zt' + 2 pi n1 u zr - sqrt(q_t) xi``. For n1 = 0: the 4 states of the
        paper with ``w = zr' = sqrt(q_t) xi``.
    """
    c = _check_damping(damping)
    return _closed_loop(car, c * RELATIVE_VELOCITY, road, speed)  # U = c v


RELATIVE_VELOCITY = np.array([[1.0, -1.0, 0.0, 0.0]])
"""v = X1 - X2 = zs' - zt' as a (1, 4) row on the paper's state."""


def _closed_loop(car: QuarterCarParams, gain: np.ndarray, road: RoadSpec, speed: float
                 ) -> AugmentedSystem:
    """The car with ``U = gain @ X`` (gain (1, 4)) and its road filter; see `road_augmented`."""
    u = _check_speed(speed)
    ss = state_space(car)
    relative_velocity = RELATIVE_VELOCITY
    a_cl = ss.A + ss.B @ gain
    c_out = np.vstack([
        ss.C[0] + ss.D[0] @ gain,  # SMA
        ss.C[1],  # SWS
        car.tire_stiffness * ss.C[2],  # DTL
        relative_velocity[0],  # v
    ])
    sqrt_q = math.sqrt(road.velocity_noise_intensity(u))
    alpha = 2.0 * math.pi * road.cutoff_spatial_frequency * u
    if alpha == 0.0:
        return AugmentedSystem(A=_frozen(a_cl), G=_frozen(ss.G * sqrt_q), C=_frozen(c_out))
    a_aug = np.zeros((5, 5))
    a_aug[:4, :4] = a_cl
    a_aug[:4, 4:] = ss.G * -alpha  # w = zr' = -alpha zr + ...
    a_aug[4, 4] = -alpha
    g_aug = np.vstack([ss.G, [[1.0]]]) * sqrt_q
    c_aug = np.hstack([c_out, np.zeros((4, 1))])
    return AugmentedSystem(A=_frozen(a_aug), G=_frozen(g_aug), C=_frozen(c_aug))


def stationary_covariance(
    car: QuarterCarParams, damping: float, road: RoadSpec, speed: float
) -> np.ndarray:
    """Stationary state covariance P of `road_augmented`: ``A P + P A^T + G G^T = 0``.

    Returns an (n, n) ndarray. Raises ParameterError for damping = 0: an undamped quarter car
    (the tire is a lossless spring) has purely imaginary poles, so its response to a random road
    grows without bound whatever n1 is, and no stationary state exists.
    """
    return _solve(car, damping, road, speed)[1]


def _solve(
    car: QuarterCarParams, damping: float, road: RoadSpec, speed: float
) -> tuple[AugmentedSystem, np.ndarray]:
    if _check_damping(damping) == 0.0:
        raise ParameterError(
            "damping = 0: no stationary response exists; an undamped quarter car has purely "
            "imaginary poles, so its variance on a random road grows without bound (with "
            "n1 = 0 the road is even a random walk). Accepted range for stationary statistics "
            "is damping > 0 [N s/m]"
        )
    system = road_augmented(car, damping, road, speed)
    p = scipy.linalg.solve_continuous_lyapunov(system.A, -system.G @ system.G.T)
    return system, 0.5 * (p + p.T)


def stationary_rms(
    car: QuarterCarParams, damping: float, road: RoadSpec, speed: float
) -> StationaryResult:
    """Exact stationary RMS of SMA, DTL, SWS and v, and the mean damper power, by Lyapunov.

    Output variances are ``diag(C P C^T)`` with P from `stationary_covariance`; the mean
    dissipated power is ``c E[v^2]`` [W].
    """
    with _solvable(car):
        system, p = _solve(car, damping, road, speed)
        var = _checked_variance(np.einsum("ij,jk,ik->i", system.C, p, system.C))
        rms = dict(zip(OUTPUTS, np.sqrt(var).tolist()))
        return StationaryResult(
            sma_rms=rms["sma"],
            dtl_rms=rms["dtl"],
            sws_rms=rms["sws"],
            velocity_rms=rms["velocity"],
            power_dissipated_mean=float(damping) * rms["velocity"] ** 2,
        )


def feedback_stationary_rms(
    car: QuarterCarParams, gain: np.ndarray, road: RoadSpec, speed: float
) -> StationaryResult:
    """Exact stationary RMS with an ideal actuator ``F = -gain @ X`` (full-state feedback, unclipped).

    ``gain`` is K, shape (4,) or (1, 4), on X = [zs', zt', zs - zt, zt - zr] (the LQR's
    ``F_ideal = -K X``, `regen_mj.controllers.lqr.lqr_gain`); the force may be active (F v < 0).
    Outputs as `stationary_rms` from the closed-loop Lyapunov equation, with
    ``power_dissipated_mean = E[F v]`` [W] (negative when the actuator feeds power in on average).
    Raises ParameterError for a gain of the wrong shape or one that leaves the loop unstable.
    """
    k = np.asarray(gain, dtype=float).reshape(1, -1)
    if k.shape != (1, 4) or not np.all(np.isfinite(k)):
        raise ParameterError(f"gain of shape {np.shape(gain)}: accepted is K, 4 finite numbers "
                             "[N s/m, N s/m, N/m, N/m] on [zs', zt', zs - zt, zt - zr]")
    with _solvable(car):
        system = _closed_loop(car, -k, road, speed)
        slowest = float(np.max(np.linalg.eigvals(system.A).real))
        if not slowest < 0:
            raise ParameterError(f"gain {k[0].tolist()}: the closed loop is not asymptotically stable "
                                 f"(slowest pole {slowest:.3g} 1/s), so no stationary response exists")
        p = scipy.linalg.solve_continuous_lyapunov(system.A, -system.G @ system.G.T)
        p = 0.5 * (p + p.T)
        var = _checked_variance(np.einsum("ij,jk,ik->i", system.C, p, system.C))
        rms = dict(zip(OUTPUTS, np.sqrt(var).tolist()))
        force = np.zeros((1, system.n_states))
        force[0, :4] = -k[0]
        power = float((force @ p @ system.C[OUTPUTS.index("velocity")]).item())  # E[F v]
    return StationaryResult(sma_rms=rms["sma"], dtl_rms=rms["dtl"], sws_rms=rms["sws"],
                            velocity_rms=rms["velocity"], power_dissipated_mean=power)


def road_input_power(car: QuarterCarParams, road: RoadSpec, speed: float) -> float:
    """Mean power [W] a quarter car draws from a road whose vertical velocity is white noise.

    ``P = Kt q_t / 2 = pi^2 Kt Gd(n0) n0^2 u`` (ISO 8608 one-sided convention; times
    ``road.convention_factor`` for the paper's literal filter). Zuo and Zhang's invariant.

    Why it holds: the car's mechanical energy
    ``E = ms zs'^2/2 + mt zt'^2/2 + Ks (zs - zt)^2/2 + Kt (zt - zr)^2/2`` changes as
    ``dE = -F v dt - Kt (zt - zr) dzr + (Kt/2) q_t dt``. With ``dzr = sqrt(q_t) dW`` the middle term
    is an Ito integral of a non-anticipating integrand, so its mean is zero, and the last is the
    Ito correction of the tire spring's quadratic energy, driven by the road's Brownian motion. In
    a stationary state E[dE] = 0, so ``E[F v] = Kt q_t / 2`` whatever the damper law (linear,
    nonlinear, semi-active, any damping value) and whatever the masses and suspension spring. Only
    the tire stiffness and the road matter.

    It is exact only for n1 = 0. With a low cutoff n1 > 0 the road velocity is no longer white
    (``zr' = -2 pi n1 u zr + sqrt(q_t) xi``), the extra term ``2 pi n1 u Kt E[(zt - zr) zr]`` no
    longer averages to zero, and the dissipated power differs slightly (by well under 1 % on the
    paper's car with n1 = 0.01 /m). This function ignores ``road.cutoff_spatial_frequency``.
    """
    u = _check_speed(speed)
    return 0.5 * car.tire_stiffness * road.velocity_noise_intensity(u)


def mass_matrix(car: QuarterCarParams) -> np.ndarray:
    """M [kg], (2, 2), coordinates [zs, zt]: diag(ms, mt)."""
    return np.diag([car.sprung_mass, car.unsprung_mass])


def stiffness_matrix(car: QuarterCarParams) -> np.ndarray:
    """K [N/m], (2, 2), coordinates [zs, zt]: [[Ks, -Ks], [-Ks, Ks + Kt]]."""
    ks, kt = car.spring_stiffness, car.tire_stiffness
    return np.array([[ks, -ks], [-ks, ks + kt]])


def modal_frequencies(car: QuarterCarParams) -> np.ndarray:
    """Undamped natural frequencies [Hz], ascending, shape (2,): body (sprung) and wheel hop.

    From the generalised eigenproblem ``K phi = omega^2 M phi``.
    """
    omega2 = scipy.linalg.eigh(stiffness_matrix(car), mass_matrix(car), eigvals_only=True)
    return np.sqrt(omega2) / (2.0 * math.pi)


def analytic_report(
    car: QuarterCarParams,
    damping: float,
    road: RoadSpec,
    speed: float,
    modes: bool = False,
) -> dict[str, float | list[float]]:
    """JSON-ready summary: the stationary RMS values, mean damper power, road input power.

    Keys: ``sma_rms`` [m/s^2], ``dtl_rms`` [N], ``sws_rms`` [m], ``velocity_rms`` [m/s],
    ``power_dissipated_mean`` [W], ``road_input_power`` [W] (the n1 = 0 invariant) and, with
    ``modes=True``, ``modes_hz`` (list of the two undamped natural frequencies [Hz]).
    """
    result = stationary_rms(car, damping, road, speed)
    report: dict[str, float | list[float]] = {
        "sma_rms": result.sma_rms,
        "dtl_rms": result.dtl_rms,
        "sws_rms": result.sws_rms,
        "velocity_rms": result.velocity_rms,
        "power_dissipated_mean": result.power_dissipated_mean,
        "road_input_power": road_input_power(car, road, speed),
    }
    if modes:
        report["modes_hz"] = [float(f) for f in modal_frequencies(car)]
    return report


# --------------------------------------------------------------------------------------------
# Frequency domain: transfer functions of the road-driven car, weighted spectra (ISO 2631-1 Wk)
# --------------------------------------------------------------------------------------------

WEIGHTINGS = (None, "wk")
"""Accepted ``weighting`` values of `spectral_statistics`: none, or ISO 2631-1 Wk (vertical)."""


@dataclass(frozen=True)
class SpectralResult:
    """Stationary statistics of one (optionally frequency-weighted) output, from its spectrum.

    ``mean_square`` = int_0^inf G(f) df and ``spectrum_square_integral`` = int_0^inf G(f)^2 df,
    with G the one-sided PSD [unit^2/Hz] of the (weighted) output.
    """

    output: str
    weighting: str | None
    mean_square: float  # [unit^2]
    spectrum_square_integral: float  # [unit^4/Hz]

    @property
    def rms(self) -> float:
        return math.sqrt(self.mean_square)

    def rms_standard_error(self, duration: float) -> float:
        """Standard error [unit] of the RMS estimated from one record of ``duration`` [s].

        For a Gaussian stationary signal the time-averaged square over T has variance
        ``(1/T) int_0^inf G(f)^2 df`` (T long against the correlation time), and the RMS's
        standard error is that standard deviation over ``2 RMS``.
        """
        t = _check_speed(duration)  # the same check: a finite number > 0
        return math.sqrt(self.spectrum_square_integral / t) / (2.0 * self.rms)


def road_transfer(system: AugmentedSystem, frequency: np.ndarray) -> np.ndarray:
    """H(j 2 pi f) = C (j w I - A)^-1 G of an `AugmentedSystem`, shape (len(f), 4 outputs).

    Rows of C in the order of `OUTPUTS`; the input is the system's unit-intensity white noise, so
    an output's one-sided PSD is ``2 |H|^2``."""
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    n = system.n_states
    eye = np.eye(n)
    s = 2j * math.pi * f
    x = np.linalg.solve(s[:, None, None] * eye - system.A, np.broadcast_to(system.G, (len(f), n, 1)))
    return (system.C @ x)[..., 0]


def spectral_statistics(
    car: QuarterCarParams,
    damping: float,
    road: RoadSpec,
    speed: float,
    *,
    output: str = "sma",
    weighting: str | None = None,
) -> SpectralResult:
    """Exact stationary statistics of one output of the passive car by integrating its spectrum.

    ``G(f) = 2 |H(j 2 pi f) W(j 2 pi f)|^2`` with H from `road_transfer` (the same augmented system
    `stationary_rms` solves by Lyapunov) and W the weighting (``"wk"``: ISO 2631-1 Wk,
    `regen_mj.comfort.wk_response`; None: 1). The integral runs over log f on pieces split at the
    road cutoff, the modes and the weighting's corners (adaptive quadrature, rtol 1e-12). Without a
    weighting it reproduces the Lyapunov variance (tested to 1e-8).
    """
    import scipy.integrate

    from .comfort import (WK_HIGH_PASS_HZ, WK_LOW_PASS_HZ, WK_STEP_HIGH_HZ, WK_STEP_LOW_HZ,
                          WK_TRANSITION_HZ, wk_response)

    if output not in OUTPUTS:
        raise ParameterError(f"output {output!r}: accepted are {', '.join(OUTPUTS)}")
    if weighting not in WEIGHTINGS:
        raise ParameterError(f"weighting {weighting!r}: accepted are none or 'wk'")
    if _check_damping(damping) == 0.0:
        _solve(car, damping, road, speed)  # raises the no-stationary-state error
    system = road_augmented(car, damping, road, speed)
    row = OUTPUTS.index(output)

    def psd(f: float) -> float:
        h = road_transfer(system, np.array([f]))[0, row]
        if weighting == "wk":
            h = h * wk_response(f)
        return 2.0 * abs(h) ** 2

    with _solvable(car):
        corners = [road.cutoff_spatial_frequency * speed, *modal_frequencies(car).tolist()]
    if weighting == "wk":
        corners += [WK_HIGH_PASS_HZ, WK_STEP_LOW_HZ, WK_STEP_HIGH_HZ, WK_TRANSITION_HZ, WK_LOW_PASS_HZ]
    edges = sorted({1e-6, 1e3, 1e6, 1e12, *[c for c in corners if 1e-6 < c < 1e3]})

    def integrate(power: int) -> float:
        total = 0.0
        for lo, hi in zip(edges[:-1], edges[1:]):
            value, _ = scipy.integrate.quad(lambda u: psd(math.exp(u)) ** power * math.exp(u),
                                            math.log(lo), math.log(hi), epsrel=1e-12, epsabs=0.0, limit=400)
            total += value
        return total

    with _solvable(car):
        mean_square, square_integral = _checked_variance(np.array([integrate(1), integrate(2)]))
    return SpectralResult(output=output, weighting=weighting, mean_square=float(mean_square),
                          spectrum_square_integral=float(square_integral))


def stationary_wk_rms(car: QuarterCarParams, damping: float, road: RoadSpec, speed: float) -> float:
    """Exact stationary ISO 2631-1 Wk-weighted SMA RMS [m/s^2] of the linear passive car."""
    return spectral_statistics(car, damping, road, speed, output="sma", weighting="wk").rms
