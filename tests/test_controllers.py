"""Semi-active controllers and the clipping layer, against theory and their own guarantees.

What each test would catch is in its docstring. Statistical tests use fixed seeds and bands set
from the measured standard error (numbers in the docstrings, regenerate them with ``-s``).
"""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from conftest import assert_same_roots
from regen_mj.controllers import paper_lqr
from regen_mj.controllers.lqr import lqr_gain, paper_weights, weighting_matrices
from regen_mj.controllers.weights import read_weights, write_weights
from regen_mj import cli
from regen_mj.analysis import road_input_power, state_space
from regen_mj.control import Observation, controller_names, make_controller
from regen_mj.elemrd import Elemrd
from regen_mj.params import ElemrdParams, ParameterError, QuarterCarParams, VehicleParams
from regen_mj.road import RoadSpec
from regen_mj.rollout import RunConfig, run, run_batch
from regen_mj.semiactive import SemiActiveLayer

SEMI_ACTIVE = ("lqr", "lqr-paper", "pid", "skyhook", "groundhook", "hybrid")
PAPER_Q = (3.157e6, 2.931e7, 1.118e11)


def _relative_error(values: np.ndarray, exact: float) -> tuple[float, float]:
    """(relative error of the mean, standard error of the mean relative to exact)."""
    return values.mean() / exact - 1.0, values.std(ddof=1) / math.sqrt(len(values)) / exact


# -- LQR against the Riccati equation ---------------------------------------------------------------
@pytest.mark.parametrize("q", [PAPER_Q, (1.0e5, 1.0e3, 1.0e9), (1.0e7, 1.0e9, 0.0)],
                         ids=["paper", "light-sws", "no-tire"])
def test_lqr_gain_solves_riccati(q):
    """Catches a gain from the wrong matrices (Q, R, N from C and D), a dropped cross term, or the
    wrong sign convention for U: K must be R^-1 (B'S + N') with S solving the cross-term CARE
    A'S + SA - (SB + N) R^-1 (B'S + N') + Q = 0, and A - BK must be stable."""
    car = QuarterCarParams()
    ss = state_space(car)
    q_, r, n = weighting_matrices(car, *q)
    k, s, poles = lqr_gain(car, *q)
    residual = ss.A.T @ s + s @ ss.A - (s @ ss.B + n) @ np.linalg.solve(r, ss.B.T @ s + n.T) + q_
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(q_))
    np.testing.assert_allclose(k, np.linalg.solve(r, ss.B.T @ s + n.T), rtol=1e-9)
    np.testing.assert_allclose(s, s.T, rtol=1e-9, atol=1e-9 * np.max(np.abs(s)))
    eig = np.linalg.eigvalsh(0.5 * (s + s.T))
    assert np.all(eig >= -1e-12 * eig.max())  # S >= 0 (singular when a weight is zero)
    assert np.all(np.linalg.eigvals(ss.A - ss.B @ k).real < 0)
    assert_same_roots(np.linalg.eigvals(ss.A - ss.B @ k), poles, rtol=1e-8)
    # The cost the gain minimises is the paper's: Y' Q0 Y with Y = C X + D U, for any X and U.
    rng = np.random.default_rng(0)
    x, u = rng.normal(size=(4, 1)), rng.normal(size=(1, 1))
    y = ss.C @ x + ss.D @ u
    direct = (y.T @ np.diag(q) @ y).item()
    expanded = (x.T @ q_ @ x + u.T @ r @ u + 2 * x.T @ n @ u).item()
    assert expanded == pytest.approx(direct, rel=1e-12)


def test_paper_gain(reference, capsys):
    """Catches a preset that drifted from the paper's weights, and a gain that is not the optimum
    of the paper's cost, against two computations that share nothing with python-control's:
    (1) scipy's CARE solver with the cross term N gives P, and K = R^-1 (B'P + N') must equal the
    controller's gain; (2) the cost of the closed loop from a few initial states, computed from
    its own Lyapunov equation (A - BK)'W + W(A - BK) + Q - NK - K'N' + K'RK = 0 as x0' W x0, must
    equal the Riccati prediction x0' P x0, and a gain 5 % lower or 2 % higher must cost more."""
    q = reference["lqr"]
    weights = (q["q1"], q["q2"], q["q3"])
    assert tuple(paper_weights().values()) == weights
    car = VehicleParams().car
    controller = paper_lqr()
    k_ours = controller.gain[:, 0][None, :]
    ss = state_space(car)
    q_, r, n = weighting_matrices(car, *weights)
    p = scipy.linalg.solve_continuous_are(ss.A, ss.B, q_, r, s=n)
    k_care = np.linalg.solve(r, ss.B.T @ p + n.T)
    np.testing.assert_allclose(k_ours, k_care, rtol=1e-6)

    def closed_loop_cost(k: np.ndarray) -> np.ndarray:
        a = ss.A - ss.B @ k
        weight = q_ - n @ k - k.T @ n.T + k.T @ r @ k
        return scipy.linalg.solve_continuous_lyapunov(a.T, -weight)

    w = closed_loop_cost(k_ours)
    rng = np.random.default_rng(8)
    for x0 in rng.normal(size=(5, 4)) * [0.3, 0.5, 0.02, 0.005]:
        assert x0 @ w @ x0 == pytest.approx(x0 @ p @ x0, rel=1e-6)
        for factor in (0.95, 1.02):  # still stabilising (at 1.1 the loop is unstable: the cross
            # term voids the classical LQR gain margin)
            assert np.all(np.linalg.eigvals(ss.A - factor * ss.B @ k_ours).real < 0)
            assert x0 @ closed_loop_cost(factor * k_ours) @ x0 > x0 @ p @ x0
    _, _, poles = lqr_gain(car, *weights)
    with capsys.disabled():
        print(f"\nLQR gain, paper weights: K = {np.array2string(k_ours[0], precision=5)} "
              f"(zs', zt', zs - zt, zt - zr); poles {np.array2string(poles, precision=4)}")


@pytest.mark.slow
def test_active_lqr_cost_matches_riccati():
    """Catches an LQR that does not do what the theory says it does in the simulator: the
    observed state, the force sign, the gain's units. Unclipped (ideal actuator) on a road whose
    vertical velocity is white noise of intensity q_t, the optimal mean cost rate is exactly
    q_t G'SG (S the Riccati solution), and each output's variance is diag(Cy P Cy') with P
    the closed-loop Lyapunov solution.

    16 seeds x 25 s (after 5 s warm-up): standard errors 1.5 % (J), 0.7 % (SMA), 0.7 % (DTL),
    2.4 % (SWS: the slow body mode, poles at -1.2 1/s, decorrelates slowly); with the 0.5 %
    discretisation bias, bands of 5 % (J), 3 % (SMA, DTL) and 8 % (SWS) are 3-4 standard errors.
    Measured: J +1.1 %, SMA +1.0 %, DTL +0.05 %, SWS +1.9 %. A gain off by a factor 2 either way
    raises the exact J by 37-40 %."""
    vehicle = VehicleParams()
    car = vehicle.car
    road = RoadSpec(road_class="C", cutoff_spatial_frequency=0.0)
    config = RunConfig(duration=30.0, warmup=5.0, road=road)
    ss = state_space(car)
    k, s, _ = lqr_gain(car, *PAPER_Q)
    qt = road.velocity_noise_intensity(config.speed)
    predicted = qt * (ss.G.T @ s @ ss.G).item()
    closed = ss.A - ss.B @ k
    p = scipy.linalg.solve_continuous_lyapunov(closed, -qt * ss.G @ ss.G.T)
    cy = ss.C - ss.D @ k
    var = np.diag(cy @ p @ cy.T)
    assert float(np.dot(PAPER_Q, var)) == pytest.approx(predicted, rel=1e-9)  # two theories agree

    result = run_batch(paper_lqr(vehicle, active=True), config, vehicle, seeds=range(500, 516))
    m = result.metrics
    kt = car.tire_stiffness
    cost = PAPER_Q[0] * m["sma_rms"] ** 2 + PAPER_Q[1] * m["sws_rms"] ** 2 + PAPER_Q[2] * (m["dtl_rms"] / kt) ** 2
    checks = [("J", cost, predicted, 0.05), ("sma_rms", m["sma_rms"], math.sqrt(var[0]), 0.03),
              ("sws_rms", m["sws_rms"], math.sqrt(var[1]), 0.08),
              ("dtl_rms", m["dtl_rms"], kt * math.sqrt(var[2]), 0.03)]
    for label, values, exact, band in checks:
        error, standard_error = _relative_error(values, exact)
        print(f"{label}: simulated {values.mean():.5g}, theory {exact:.5g}, {100 * error:+.2f} % "
              f"(standard error {100 * standard_error:.2f} %)")
        assert abs(error) < band, label


# -- the clipping layer ---------------------------------------------------------------------------
def _random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Deflections, velocities and demands spanning the pre-yield zone, v = 0 and the MR limit."""
    x = rng.uniform(-0.06, 0.06, n)
    v = np.concatenate([rng.normal(0.0, 0.5, n // 2), rng.normal(0.0, 0.01, n - n // 2 - 3), [0.0, 1e-12, -1e-12]])
    force = rng.normal(0.0, 1200.0, n) * rng.choice([0.01, 1.0, 3.0], n)
    return x, v, force


@pytest.mark.parametrize("params", [ElemrdParams(), ElemrdParams(load_resistance=math.inf, max_current=1.2),
                                    ElemrdParams(load_resistance=2.0, cogging_force_peak=0.0,
                                                 sign_velocity=0.005)],
                         ids=["matched", "open-1.2A", "2ohm-nocog"])
def test_layer_never_injects_energy_and_realises_what_it_can(params):
    """Catches a clipping rule with the wrong sign (the paper's printed rule), a current outside
    [0, I_max], a demand realised through the plain sign instead of the regularised one (so the
    applied force differs from the asked one in the pre-yield zone), or the wrong passive parts
    subtracted (load, cogging). Over random states: Fa v >= 0 and 0 <= I <= I_max always; the
    applied force equals the asked one wherever it is realisable; elsewhere Fa is zero (not
    dissipative) or at the MR limit (saturated)."""
    rng = np.random.default_rng(42)
    x, v, force = _random_states(rng, 20000)
    elemrd = Elemrd(params)
    for saturate in (True, False):
        layer = SemiActiveLayer(params, saturate=saturate)
        current = layer.current(force, x, v)
        assert np.all(current >= 0.0) and np.all(current <= params.max_current)
        np.testing.assert_array_equal(current, elemrd.current_for_yield_force(layer.yield_force(force, x, v)))
        applied = elemrd.evaluate(x, v, elemrd.yield_force(current), current)
        assert np.all(applied.force_mr * v >= 0.0)
        passive = applied.force - applied.force_mr
        np.testing.assert_allclose(layer.passive_force(x, v), passive, rtol=1e-12, atol=1e-9)
        asked = force - passive
        sign = np.tanh(v / params.sign_velocity)
        limit = layer.max_yield_force * np.abs(sign)
        dissipative = asked * sign > 0
        within = dissipative & (np.abs(asked) <= limit)
        beyond = dissipative & ~within
        assert min(within.mean(), beyond.mean(), (~dissipative).mean()) > 0.05  # every branch seen
        np.testing.assert_allclose(applied.force[within], force[within], rtol=1e-12, atol=1e-9)
        assert np.all(applied.force_mr[~dissipative] == 0.0)
        if saturate:
            np.testing.assert_allclose(applied.force_mr[beyond], np.sign(v[beyond]) * limit[beyond], rtol=1e-12)
        else:
            assert np.all(applied.force_mr[beyond] == 0.0)


class _ReversedLayer(SemiActiveLayer):
    """A deliberately wrong clipping rule, the paper's printed one made implementable: the MR part
    acts where Fa_ideal v < 0 (with the demand's magnitude, in the only sense an MR damper can push)
    and is zero where the demand is dissipative. Its force still dissipates (Fa v >= 0)."""

    def yield_force(self, desired_force, deflection, velocity):
        asked = desired_force - self.passive_force(deflection, velocity)
        sign = np.tanh(velocity / self.params.sign_velocity)
        c1 = np.where(asked * sign < 0, np.abs(asked / np.where(sign == 0.0, 1.0, sign)), 0.0)
        return np.minimum(c1, self.max_yield_force)


def _realisation_error(layer: SemiActiveLayer, params: ElemrdParams) -> float:
    """Largest |applied - demanded| [N] over random states where the demand is realisable
    (dissipative and within the MR limit), after checking Fa v >= 0 everywhere."""
    x, v, force = _random_states(np.random.default_rng(5), 20000)
    elemrd = Elemrd(params)
    current = layer.current(force, x, v)
    applied = elemrd.evaluate(x, v, elemrd.yield_force(current), current)
    assert np.all(applied.force_mr * v >= 0.0)
    asked = force - layer.passive_force(x, v)
    sign = np.tanh(v / params.sign_velocity)
    within = (asked * sign > 0) & (np.abs(asked) <= layer.max_yield_force * np.abs(sign))
    assert within.mean() > 0.05
    return float(np.max(np.abs(applied.force[within] - force[within])))


def test_reversed_clipping_rule_fails():
    """The road-input invariant (test_road_input_invariant*) holds for ANY force law, so a reversed
    clipping rule passes it; this test is the one that catches it. (1) Wherever a demand is
    realisable the applied force equals it, and Fa v >= 0 always. (2) The clipped paper-weight LQR
    beats passive on comfort: SMA RMS at least 10 % lower, pooled over 4 common roads.
    The correct layer must pass both, the reversed one (`_ReversedLayer`) must fail both, so the
    test is seen to fail for the reason it names. Measured (4 roads x 10 s after a 2 s warm-up):
    correct -20 to -27 % per road; reversed +24 to +41 % on three roads and -19 % on the fourth,
    while both dissipate within 4 % of each other (the invariant cannot tell them apart)."""
    vehicle = VehicleParams()
    params = vehicle.elemrd
    assert _realisation_error(SemiActiveLayer(params), params) < 1e-6
    assert _realisation_error(_ReversedLayer(params), params) > 100.0

    config = RunConfig(duration=12.0, warmup=2.0)
    seeds = list(range(900, 904))
    passive = run_batch(make_controller("passive", damping=1500.0), config, vehicle, seeds=seeds).metrics
    reversed_lqr = paper_lqr(vehicle)
    reversed_lqr.layer = _ReversedLayer(params)
    ratio = {}
    for label, controller in (("correct", paper_lqr(vehicle)), ("reversed", reversed_lqr)):
        sma = run_batch(controller, config, vehicle, seeds=seeds).metrics["sma_rms"]
        ratio[label] = math.sqrt(np.mean(sma**2) / np.mean(passive["sma_rms"] ** 2))
    print("SMA RMS vs passive:", {k: f"{100 * (v - 1):+.1f} %" for k, v in ratio.items()})
    assert ratio["correct"] < 0.9
    assert ratio["reversed"] > 0.9


def test_layer_shapes_and_scalars():
    """Catches buffers shared between calls of different widths, or broadcasting that breaks."""
    layer = SemiActiveLayer()
    a = layer.current(np.array([500.0, -500.0]), np.zeros(2), np.array([0.1, -0.1]))
    b = layer.current(np.array([500.0, -500.0, 0.0]), np.zeros(3), np.array([0.1, -0.1, 0.1]))
    np.testing.assert_array_equal(a, b[:2])
    assert b[2] == 0.0
    assert layer.current(500.0, 0.0, 0.1).shape == ()
    first = layer.current(np.array([500.0]), np.zeros(1), np.array([0.1]))
    layer.current(np.array([0.0]), np.zeros(1), np.array([0.1]))
    assert first[0] > 0  # a returned current is not overwritten by the next call


# -- every semi-active law ------------------------------------------------------------------------
def _make(name: str, vehicle: VehicleParams, **params):
    return make_controller(name, vehicle=vehicle, **params)


# A second parameter set per law, for the per-simulation arrays.
ALTERNATIVE = {
    "lqr": {"q1": 1.0e6, "q2": 1.0e6, "q3": 3.0e10},
    "lqr-paper": None,  # a preset: no parameters to vary
    "pid": {"kp": 1500.0, "ki": 0.0, "kd": 60.0, "tau_i": 2.0},
    "skyhook": {"c_sky": 4000.0},
    "groundhook": {"c_ground": 1000.0},
    "hybrid": {"c_sky": 3000.0, "c_ground": 500.0},
}


@pytest.mark.parametrize("name", SEMI_ACTIVE)
def test_batch_equals_single_per_simulation_parameters(name):
    """Catches a batched controller that mixes simulations (a gain or integrator state applied to
    the wrong row), state that leaks between runs, or a result that depends on the batch width:
    simulation i of a batch with per-simulation parameters equals a single run with its set,
    bit for bit; the semi-active guarantees hold at every step of the log."""
    vehicle = VehicleParams(elemrd=ElemrdParams(mr_time_constant=0.005))
    config = RunConfig(duration=1.5, warmup=0.5, seed=7)
    default = _make(name, vehicle).describe()
    params = [k for k in default if k != "controller"] if ALTERNATIVE[name] is not None else []
    alt = {k: ALTERNATIVE[name].get(k, default[k]) for k in params} if params else {}
    arrays = {k: np.array([default[k], alt[k], default[k]]) for k in params}
    batch = run_batch(_make(name, vehicle, **arrays) if params else _make(name, vehicle), config, vehicle,
                      seeds=[3, 7, 7], record=True)
    single = _make(name, vehicle, **alt)
    one = run(single, config, vehicle)
    again = run(single, config, vehicle)  # reset clears integrators and lags
    for key, values in one.log.items():
        np.testing.assert_array_equal(batch.log[key][:, 1], values[:, 0], err_msg=key)
        np.testing.assert_array_equal(again.log[key], values, err_msg=key)
    for key, values in one.metrics.items():
        assert batch.metrics[key][1] == values[0], key
    if params and any(default[k] != alt[k] for k in params):
        assert not np.array_equal(batch.log["coil_current"][:, 1], batch.log["coil_current"][:, 2])
    log = batch.log
    assert np.all(log["force_mr"] * log["suspension_velocity"] >= 0.0)
    assert np.all((log["coil_current"] >= 0.0) & (log["coil_current"] <= vehicle.elemrd.max_current))
    assert np.any(log["coil_current"] > 0.1)  # the law actually commands something
    summary = batch.summary(1)
    assert summary["controller"]["controller"] == name
    json.dumps(summary["controller"])


def test_semi_active_tracks_its_demand_in_a_run():
    """Catches a layer fed a different state from the one the engine applies the force at (a
    step's lag, the wrong deflection), seen end to end: in a recorded LQR run with no MR lag the
    applied force equals the LQR force wherever that is realisable."""
    vehicle = VehicleParams()
    controller = paper_lqr(vehicle)
    result = run(controller, RunConfig(duration=2.0, warmup=0.0, seed=3), vehicle)
    log = {k: v[:, 0] for k, v in result.log.items()}
    zs, x, zr = log["body_position"], log["suspension_deflection"], log["road_height"]
    v = log["suspension_velocity"]
    # zs' and zt' at step k: semi-implicit Euler stores the velocity the next position used.
    zs_dot = np.diff(zs) / result.config.dt
    state = np.stack([zs_dot, zs_dot - v[1:], x[1:], zs[1:] - x[1:] - zr[1:]])
    ideal = -(controller.gain[:, 0] @ state)
    passive = log["force"][1:] - log["force_mr"][1:]
    sign = np.tanh(v[1:] / vehicle.elemrd.sign_velocity)
    asked = ideal - passive
    within = (asked * sign > 0) & (np.abs(asked) < 0.999 * controller.layer.max_yield_force * np.abs(sign))
    assert within.mean() > 0.2
    np.testing.assert_allclose(log["force"][1:][within], ideal[within], rtol=1e-6, atol=1e-6)


class _Stack:
    """Several controllers side by side in one batch (rows in order), to share the per-step cost."""

    output = "current"

    def __init__(self, controllers, widths):
        self.controllers, self.widths = controllers, widths
        edges = np.cumsum([0, *widths])
        self.slices = [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]

    def reset(self, nsim, dt):
        assert nsim == sum(self.widths)
        for controller, width in zip(self.controllers, self.widths):
            controller.reset(width, dt)

    def __call__(self, obs):
        fields = ("body_position", "suspension_deflection", "suspension_velocity", "body_velocity",
                  "body_acceleration", "road_height")
        return np.concatenate([
            controller(Observation(**{f: getattr(obs, f)[rows] for f in fields}, time=obs.time))
            for controller, rows in zip(self.controllers, self.slices)])

    def describe(self):
        return {"controller": "stack"}


@pytest.mark.slow
def test_road_input_invariant_semi_active():
    """Catches an engine that, with a semi-active law, does not integrate the force it logs (a
    force applied that is not the one logged, a road input of the wrong intensity, a switching
    rule the integrator cannot follow): on a white-velocity road the mean power the suspension
    dissipates is pi^2 Kt Gd(n0) n0^2 u whatever the damper law (Zuo and Zhang). Because it holds
    for ANY law, it says nothing about the law itself: a sign-wrong or reversed clipping rule
    passes it (test_reversed_clipping_rule_fails is the test for that). Every law runs in one
    batch on 12 common seeds.

    12 seeds x 20 s (after 5 s warm-up) per law: standard errors 1.8-2.5 % of the invariant (the
    spread grows with the DTL RMS, through the Ito term Kt (zt - zr) dzr); the 7 % band is
    2.8-3.9 standard errors wide. The laws share their roads, so their errors move together. Seeds 400-431 x 30 s gave skyhook +2.5 % +- 1.6 % at both
    dt = 0.5 and 0.25 ms, so the discretisation bias is below the noise."""
    vehicle = VehicleParams()
    road = RoadSpec(road_class="C", cutoff_spatial_frequency=0.0)
    config = RunConfig(duration=25.0, warmup=5.0, road=road)
    invariant = road_input_power(vehicle.car, road, config.speed)
    names = SEMI_ACTIVE[1:]
    seeds = list(range(600, 612))
    stack = _Stack([_make(name, vehicle) for name in names], [len(seeds)] * len(names))
    power = run_batch(stack, config, vehicle, seeds=seeds * len(names)).metrics["power_dissipated_mean"]
    failed = []
    for name, rows in zip(names, stack.slices):
        error, standard_error = _relative_error(power[rows], invariant)
        print(f"{name}: mean F v {power[rows].mean():.2f} W, invariant {invariant:.2f} W, "
              f"{100 * error:+.2f} % (standard error {100 * standard_error:.2f} %)")
        if abs(error) >= 0.07:
            failed.append(name)
    assert not failed


def test_observation_of_each_law():
    """Catches a law reading privileged state it claims not to need: skyhook, groundhook, hybrid
    and PID give the same command whatever the road height; LQR does not."""
    vehicle = VehicleParams()
    rng = np.random.default_rng(3)
    base = dict(body_position=rng.normal(0, 0.01, 8), suspension_deflection=rng.normal(0, 0.01, 8),
                suspension_velocity=rng.normal(0, 0.2, 8), body_velocity=rng.normal(0, 0.1, 8),
                body_acceleration=rng.normal(0, 1.0, 8))
    for name in SEMI_ACTIVE:
        commands = []
        for road in (np.zeros(8), rng.normal(0, 0.02, 8)):
            controller = _make(name, vehicle)
            controller.reset(8, 5e-4)
            commands.append(controller(Observation(**base, road_height=road)).copy())
        same = np.array_equal(commands[0], commands[1])
        assert same == (not name.startswith("lqr")), name


# -- parameters, weights files, CLI -----------------------------------------------------------------
@pytest.mark.parametrize("name, params, match", [
    ("lqr", {"q1": 0.0}, "q1"),
    ("lqr", {"q2": -1.0}, "q2"),
    ("lqr", {"q3": math.nan}, "q3"),
    ("lqr", {"q1": np.ones(3), "q2": np.ones(2)}, "shapes"),
    ("lqr", {"q1": np.ones((2, 2))}, "q1"),
    ("lqr", {"q1": 1.0e5, "q2": 0.0, "q3": 1.0e9}, "0 < q2"),  # documented: q2 > 0 (lqr_gain)
    ("pid", {"kd": 360.0}, "kd"),
    ("pid", {"tau_i": 0.0}, "tau_i"),
    ("pid", {"kp": "fast"}, "kp"),
    ("skyhook", {"c_sky": -5.0}, "c_sky"),
    ("groundhook", {"c_ground": math.inf}, "c_ground"),
    ("hybrid", {"c_sky": [1.0, -1.0]}, "c_sky"),
    ("skyhook", {"vehicle": "car"}, "vehicle"),
])
def test_bad_parameters(name, params, match):
    """Catches parameters that would run but mean nothing (negative damping, a non-stabilising
    weight, a derivative gain at which the delayed loop diverges)."""
    with pytest.raises(ParameterError, match=match):
        make_controller(name, **params)


@pytest.mark.parametrize("name", SEMI_ACTIVE)
def test_reset_checks_the_batch_width(name):
    """Catches per-simulation parameters silently broadcast to a batch of another size."""
    default = _make(name, VehicleParams()).describe()
    params = {k: np.full(3, v) for k, v in default.items()
              if k != "controller" and ALTERNATIVE[name] is not None}
    controller = _make(name, VehicleParams(), **params)
    controller.reset(3, 5e-4)
    if params:
        with pytest.raises(ParameterError, match=r"\(4,\)"):
            controller.reset(4, 5e-4)


def test_weights_round_trip(tmp_path):
    """Catches a weights file that loses digits, keys or the controller name."""
    params = {"q1": 3.157e6 + 0.1, "q2": 1 / 3, "q3": 1.118e11}
    path = write_weights(tmp_path / "w.toml", "lqr", params,
                         metadata={"seed": 3, "note": 'front "P"', "psi": [0.1, 0.2], "ok": True})
    assert read_weights(path) == ("lqr", params)
    name, back = read_weights(path)
    assert all(back[k] == params[k] for k in params)  # bit for bit
    name, preset = read_weights(Path(str(resources.files("regen_mj.controllers") / "presets" / "lqr-paper.toml")))
    assert name == "lqr" and preset == paper_weights()


@pytest.mark.parametrize("text, match", [
    (None, "does not exist"),
    ("controller = ", "not valid TOML"),
    ('controller = "warp-drive"\n[parameters]\nq1 = 1.0\n', "warp-drive"),
    ('[parameters]\nq1 = 1.0\n', "needs controller"),
    ('controller = "lqr"\n', "parameters"),
    ('controller = "lqr"\n[parameters]\nq1 = "big"\n', "q1"),
    ('controller = "lqr"\n[parameters]\nq1 = [1.0, 2.0]\n', "q1"),
    ('controller = "lqr"\nweights = 1\n[parameters]\nq1 = 1.0\n', "key 'weights' does not exist; available are: controller"),
])
def test_bad_weights_files(tmp_path, text, match):
    """Catches a missing, malformed or foreign weights file read as something else."""
    path = tmp_path / "w.toml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(ParameterError, match=match):
        read_weights(path)
    with pytest.raises(ParameterError):
        write_weights(tmp_path / "missing" / "w.toml", "lqr", {"q1": 1.0})
    with pytest.raises(ParameterError, match="warp"):
        write_weights(tmp_path / "x.toml", "warp", {"q1": 1.0})


def _cli_json(capsys, *argv: str) -> dict:
    assert cli.main(["run", "--duration", "1.5", "--warmup", "0.5", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_cli_runs_every_controller(capsys):
    """Catches a registered controller the CLI cannot build or run, and a --controller help that
    forgets one."""
    names = controller_names()
    assert set(SEMI_ACTIVE) | {"passive", "constant-current"} <= set(names)
    for name in names:
        out = _cli_json(capsys, "--controller", name)
        assert out["controller"]["controller"] == name
        assert math.isfinite(out["sma_rms"])
    with pytest.raises(SystemExit):
        cli.main(["run", "--help"])
    help_text = capsys.readouterr().out
    for name in names:
        assert name in help_text


def test_cli_weights_and_options(tmp_path, capsys):
    """Catches --weights not reaching the controller, options that do not override it, and
    options accepted by a law that ignores them."""
    path = write_weights(tmp_path / "pid.toml", "pid", {"kp": 1800.0, "ki": 500.0, "kd": 20.0})
    from_file = _cli_json(capsys, "--weights", str(path))
    flags = _cli_json(capsys, "--controller", "pid", "--kp", "1800", "--ki", "500", "--kd", "20")
    assert from_file == flags and from_file["controller"]["kp"] == 1800.0
    override = _cli_json(capsys, "--controller", "pid", "--weights", str(path), "--kp", "900")
    assert override["controller"]["kp"] == 900.0 and override["controller"]["ki"] == 500.0
    paper = _cli_json(capsys, "--controller", "lqr-paper")
    preset = _cli_json(capsys, "--controller", "lqr", "--q1", "3.157e6", "--q2", "2.931e7", "--q3", "1.118e11")
    preset_file = _cli_json(capsys, "--weights", str(resources.files("regen_mj.controllers") / "presets" / "lqr-paper.toml"))
    assert preset_file == preset
    assert {k: v for k, v in paper.items() if k != "controller"} == \
        {k: v for k, v in preset.items() if k != "controller"}
    active = _cli_json(capsys, "--controller", "skyhook", "--active")
    assert active["controller"]["active"] is True and active["power_load_mean"] == 0.0
    for argv, match in [
        (["--controller", "skyhook", "--q1", "5"], "does not take --q1"),
        (["--controller", "lqr", "--weights", str(path)], "holds 'pid'"),
        (["--weights", str(tmp_path / "none.toml")], "does not exist"),
        (["--controller", "pid", "--kd", "400"], "kd"),
        (["--controller", "nope"], "available are: add, constant-current"),
        (["--controller", "hybrid", "--c-sky", "-1"], "c-sky"),
    ]:
        assert cli.main(["run", "--duration", "1", "--warmup", "0", *argv]) == 2
        captured = capsys.readouterr()
        assert match in captured.err and captured.out == "" and "Traceback" not in captured.err
        assert len(captured.err.strip().splitlines()) == 1
