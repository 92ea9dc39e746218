"""The stronger baselines (ADD, mixed skyhook-ADD, preview LQR) and the observer-based LQR, against
theory, independent solves and their own guarantees.

What each test would catch is in its docstring. Runs are short (1-6 s) on the paper's car
(`VehicleParams()`, linear but for the ELEMRD), whose filter model is exact.
"""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp

from regen_mj import cli
from regen_mj.analysis import state_space
from regen_mj.control import Observation, make_controller
from regen_mj.controllers.kalman import (KalmanObserver, default_road_intensity, euler_model,
                                         kalman_gain, measurement_model)
from regen_mj.controllers.lqr import lqr_gain, paper_weights, weighting_matrices
from regen_mj.controllers.passive import PassiveDamper
from regen_mj.controllers.preview import preview_weights
from regen_mj.params import ElemrdParams, ParameterError, VehicleParams
from regen_mj.road import RoadProfile
from regen_mj.rollout import RunConfig, run, run_batch

VEHICLE = VehicleParams()
SHORT = RunConfig(duration=1.0, warmup=0.5, seed=7)
PAPER = paper_weights()
NEW_LAWS = ("add", "sh-add", "lqr-preview", "lqr-kalman")


def _observation(rng: np.random.Generator, n: int, **overrides) -> Observation:
    fields = dict(body_position=rng.normal(0, 0.01, n), suspension_deflection=rng.normal(0, 0.01, n),
                  suspension_velocity=rng.normal(0, 0.2, n), body_velocity=rng.normal(0, 0.1, n),
                  body_acceleration=rng.normal(0, 1.0, n), road_height=rng.normal(0, 0.01, n),
                  wheel_acceleration=rng.normal(0, 5.0, n))
    fields.update(overrides)
    return Observation(**fields)


class _Stack:
    """Several controllers side by side in one batch (rows in order), to share the per-step cost."""

    output = "current"

    def __init__(self, controllers, width):
        self.controllers, self.width = controllers, width

    def reset(self, nsim, dt):
        for controller in self.controllers:
            controller.reset(self.width, dt)

    def __call__(self, obs):
        names = ("body_position", "suspension_deflection", "suspension_velocity", "body_velocity",
                 "body_acceleration", "road_height", "wheel_acceleration")
        out = []
        for i, controller in enumerate(self.controllers):
            rows = slice(i * self.width, (i + 1) * self.width)
            part = Observation(**{f: getattr(obs, f)[rows] for f in names}, time=obs.time)
            out.append(controller(part))
        return np.concatenate(out)

    def describe(self):
        return {"controller": "stack"}


# -- ADD and mixed skyhook-ADD --------------------------------------------------------------------
def test_add_and_sh_add_switch_as_published():
    """Catches a sign error in either switching rule (the damper stiffening when the body
    accelerates away from the damper force) or a swapped frequency test: the demands match the
    rules written out case by case, and mixed skyhook-ADD reduces to two-state skyhook for a very
    high crossover and to ADD for a very low one."""
    rng = np.random.default_rng(5)
    obs = _observation(rng, 4000)
    v, a, vs = obs.suspension_velocity, obs.body_acceleration, obs.body_velocity
    add = make_controller("add", vehicle=VEHICLE, c_min=200.0, c_max=3000.0, active=True)
    expected = np.array([(3000.0 if np.sign(ai) == np.sign(vi) else 200.0) * vi for ai, vi in zip(a, v)])
    np.testing.assert_array_equal(add(obs), expected)
    alpha = 2 * math.pi * 2.0
    mixed = make_controller("sh-add", vehicle=VEHICLE, c_min=200.0, c_max=3000.0, alpha=alpha, active=True)
    slow = np.abs(a) <= alpha * np.abs(vs)
    assert 0.2 < slow.mean() < 0.8  # both branches are exercised
    on = np.where(slow, np.sign(vs) == np.sign(v), np.sign(a) == np.sign(v))
    np.testing.assert_array_equal(mixed(obs), np.where(on, 3000.0, 200.0) * v)
    skyhook_like = make_controller("sh-add", vehicle=VEHICLE, c_min=200.0, c_max=3000.0, alpha=1e9, active=True)
    np.testing.assert_array_equal(skyhook_like(obs), np.where(vs * v > 0, 3000.0, 200.0) * v)
    add_like = make_controller("sh-add", vehicle=VEHICLE, c_min=200.0, c_max=3000.0, alpha=1e-9, active=True)
    np.testing.assert_array_equal(add_like(obs), add(obs))
    with pytest.raises(ParameterError, match="c_min <= c_max"):
        make_controller("add", c_min=2000.0, c_max=1000.0)
    with pytest.raises(ParameterError, match="alpha"):
        make_controller("sh-add", alpha=0.0)


def test_add_and_sh_add_beat_passive_comfort():
    """Catches ADD or skyhook-ADD that does not improve comfort at its default setting (a wrong
    switching sign makes both worse than passive): on the paper's car, 3 roads x 4 s, both lower
    the SMA RMS and the ISO 2631-1 Wk-weighted RMS below the 1500 N s/m passive car.

    Measured, ratio to passive (seeds 0-9 as 5 pairs of 6 s runs): ADD SMA 0.78-0.97, Wk 0.67-0.78;
    skyhook-ADD SMA 0.70-0.81, Wk 0.66-0.72. The bands sit above the worst pair."""
    from regen_mj import native

    config = RunConfig(duration=5.0, warmup=1.0)
    seeds = [0, 1, 2]
    # The passive car on the native engine (the same metrics as python's, docs/native.md; faster).
    passive = native.run_batch(PassiveDamper(1500.0), config, VEHICLE, seeds=seeds).metrics
    stack = _Stack([make_controller(name, vehicle=VEHICLE) for name in ("add", "sh-add")], len(seeds))
    laws = run_batch(stack, config, VEHICLE, seeds=seeds * 2).metrics

    def pooled(metrics, key, rows):
        return math.sqrt(np.mean(metrics[key][rows] ** 2))

    for name, rows, sma_band, wk_band in (("add", slice(0, 3), 0.98, 0.85), ("sh-add", slice(3, 6), 0.88, 0.80)):
        for key, band in (("sma_rms", sma_band), ("sma_wk_rms", wk_band)):
            ratio = pooled(laws, key, rows) / pooled(passive, key, slice(None))
            print(f"{name} {key}: {ratio:.3f} of passive")
            assert ratio < band, (name, key, ratio)


# -- preview LQR ---------------------------------------------------------------------------------
def test_preview_with_zero_horizon_is_the_lqr_bit_for_bit():
    """Catches a preview law that changes the LQR part (another gain, another order of the
    additions) or leaks a feed-forward at T = 0: every logged signal equals the paper LQR's; a
    0.1 s horizon changes the run."""
    lqr = run(make_controller("lqr-paper", vehicle=VEHICLE), SHORT, VEHICLE)
    zero = run(make_controller("lqr-preview", vehicle=VEHICLE, horizon=0.0), SHORT, VEHICLE)
    for key, values in lqr.log.items():
        np.testing.assert_array_equal(zero.log[key], values, err_msg=key)
    ahead = run(make_controller("lqr-preview", vehicle=VEHICLE, horizon=0.1), SHORT, VEHICLE)
    assert not np.array_equal(ahead.log["coil_current"], lqr.log["coil_current"])


def _riccati(car, q):
    """P, K of the paper's cost from scipy's CARE with the cross term (not python-control)."""
    ss = state_space(car)
    a, b = np.asarray(ss.A), np.asarray(ss.B)
    big_q, r, n = weighting_matrices(car, *q)
    p = scipy.linalg.solve_continuous_are(a, b, big_q, r, s=n)
    return p, np.linalg.solve(r, b.T @ p + n.T)


@pytest.mark.parametrize("q", [tuple(PAPER.values()), (1.0e6, 1.0e6, 3.0e10)])
def test_preview_weights_match_an_independent_solve(q):
    """Catches a wrong preview kernel (a transpose, Ac instead of Ac', the interval integral off by
    one, the 1/R or sign lost): the weights equal the road-driven costate r' = -Ac' r - P G zr'
    integrated as an ODE (DOP853) from scipy's CARE solution, to 1e-9 of the largest weight; they
    sum to zero (a road offset asks for no force)."""
    car, h, horizon = VEHICLE.car, 1e-3, 0.3
    weights = preview_weights(car, *q, horizon, h)
    p, k = _riccati(car, q)
    ss = state_space(car)
    a, b, g = np.asarray(ss.A), np.asarray(ss.B)[:, 0], np.asarray(ss.G)[:, 0]
    ac, r = a - np.outer(b, k[0]), q[0] / car.sprung_mass**2
    n = len(weights) - 1
    # y(s) = exp(Ac' s) P G and J(s) = int_0^s R^-1 B' y: the kernel's running integral.
    sol = solve_ivp(lambda s, y: np.concatenate([ac.T @ y[:4], [b @ y[:4] / r]]), (0.0, n * h),
                    np.concatenate([p @ g, [0.0]]), method="DOP853", rtol=1e-13, atol=1e-14,
                    t_eval=np.arange(n + 1) * h)
    per_interval = np.diff(sol.y[4]) / h
    expected = np.zeros(n + 1)
    expected[:n] += per_interval
    expected[1:] -= per_interval
    scale = np.max(np.abs(weights))
    assert np.max(np.abs(weights - expected)) < 1e-9 * scale
    assert abs(weights.sum()) < 1e-12 * scale
    # T = 0: the first weight is the LQR's own tire-deflection response (F = -K4 (zt - zr)).
    assert weights[0] == pytest.approx(expected[0], rel=1e-9)


def test_preview_feed_forward_is_optimal_on_the_linear_car():
    """Catches a feed-forward of the wrong sign or size: on the linear quarter car with an ideal
    actuator (exact sampled-data simulation at the 1 ms preview step, a 2 cm bump), the cost J of
    the preview law is below that of the same law with its feed-forward scaled by 0.9, 1.1 or 0
    (no preview), and a longer horizon costs less. Measured: J(1.0) = 1.326e6, J(0.9) +1.0 %,
    J(1.1) +1.6 %, no preview 2.3 x; 0.05 / 0.1 / 0.25 s of preview 1.88e6 / 1.48e6 / 1.33e6."""
    car, h = VEHICLE.car, 1e-3
    q = tuple(PAPER.values())
    k = lqr_gain(car, *q)[0][0]
    ss = state_space(car)
    a, b, g, c, d = (np.asarray(m) for m in (ss.A, ss.B, ss.G, ss.C, ss.D))
    block = np.zeros((6, 6))
    block[:4, :4], block[:4, 4], block[:4, 5] = a * h, b[:, 0] * h, g[:, 0] * h
    e = scipy.linalg.expm(block)
    phi, bd, gd = e[:4, :4], e[:4, 4], e[:4, 5]
    steps = 2500
    t = np.arange(steps + 600) * h
    road = np.where((t > 0.5) & (t < 0.6), 0.02 * np.sin(np.pi * (t - 0.5) / 0.1) ** 2, 0.0)
    q0 = np.array(q)

    def cost(horizon, scale=1.0):
        weights = scale * preview_weights(car, *q, horizon, h)
        x, total = np.zeros(4), 0.0
        for i in range(steps):
            force = -k @ x + weights @ road[i:i + len(weights)]
            y = c @ x + d[:, 0] * force
            total += q0 @ (y * y) * h
            x = phi @ x + bd * force + gd * (road[i + 1] - road[i]) / h
        return total

    best = cost(0.25)
    assert best < cost(0.25, 0.9) and best < cost(0.25, 1.1)
    assert cost(0.25, 0.0) > 2.0 * best
    assert cost(0.05) > cost(0.1) > best


def test_road_ahead_is_the_road_the_engine_applies():
    """Catches a preview read at the wrong place (an off-by-one step, the wrong speed or road):
    in a run, the road ahead at offset 0 and u dt equals the height the engine applies under the
    patch this step and the next, to rounding, for two roads in one batch."""

    class Probe:
        output = "current"

        def reset(self, nsim, dt):
            self.dt, self.ahead, self.under = dt, [], []

        def __call__(self, obs):
            road = obs.road_ahead
            self.ahead.append(road.heights(obs.time, np.array([0.0, road.speed * self.dt])))
            self.under.append(obs.road_height.copy())
            return np.zeros(len(obs.road_height))

        def describe(self):
            return {"controller": "probe"}

    probe = Probe()
    run_batch(probe, RunConfig(duration=0.5, warmup=0.0, speed=17.0), VEHICLE, seeds=[1, 2])
    ahead, under = np.array(probe.ahead), np.array(probe.under)  # (n, 2, 2), (n, 2)
    assert np.max(np.abs(ahead[:, :, 0] - under)) < 1e-12
    assert np.max(np.abs(ahead[:-1, :, 1] - under[1:])) < 1e-12
    assert np.std(under[:, 0] - under[:, 1]) > 1e-4  # two different roads


def test_preview_needs_the_road_ahead():
    """Catches a preview law that silently runs without the road (as plain LQR) where an engine
    does not show it: ParameterError naming the python engine."""
    law = make_controller("lqr-preview", vehicle=VEHICLE, horizon=0.1)
    law.reset(3, 5e-4)
    with pytest.raises(ParameterError, match="road ahead"):
        law(_observation(np.random.default_rng(1), 3))


# -- Kalman filter and the observer-based LQR ------------------------------------------------------
def test_kalman_gain_matches_independent_solves():
    """Catches a wrong filter Riccati (transposed model, noise in the wrong place, a predictor gain
    taken for the posterior one): P equals python-control's dlqe, the predictor gain Phi L equals
    dlqe's gain, and P satisfies the filter DARE to 1e-10 of |P|; the filter is stable."""
    car, dt = VEHICLE.car, 5e-4
    intensity, sa, sx = default_road_intensity(), 0.05, 5e-4
    gain, p = kalman_gain(car, dt, sa, sx, intensity)
    phi, _, e = euler_model(car, dt)
    c, _ = measurement_model(car)
    v = np.diag([sa**2, sa**2, sx**2])
    predictor, p_control, _ = control.dlqe(phi, e[:, None], c, [[intensity * dt]], v)
    assert np.max(np.abs(p_control - p)) < 1e-9 * np.max(np.abs(p))
    assert np.max(np.abs(predictor - phi @ gain)) < 1e-9 * np.max(np.abs(predictor))
    w = intensity * dt * np.outer(e, e)
    residual = phi @ p @ phi.T - phi @ p @ c.T @ np.linalg.solve(c @ p @ c.T + v, c @ p @ phi.T) + w - p
    assert np.max(np.abs(residual)) < 1e-10 * np.max(np.abs(p))
    assert np.all(np.abs(np.linalg.eigvals(phi @ (np.eye(4) - gain @ c))) < 1.0)
    np.testing.assert_array_equal(p, p.T)
    assert np.all(np.linalg.eigvalsh(p) > -1e-18)


def _bump_road() -> RoadProfile:
    x = np.arange(0.0, 80.0, 0.01)
    return RoadProfile(spacing=0.01, heights=np.where((x > 5) & (x < 6), 0.01 * np.sin(np.pi * (x - 5)) ** 2, 0.0))


def test_kalman_estimate_converges_with_exact_measurements():
    """Catches a filter whose model is not the engine's (another discretisation, a step of
    timing lost between accelerations and deflection, the wrong force): on a linear passive run
    over a 1 cm bump then flat road, measured exactly, the estimation error on the flat road
    evolves exactly as the filter's error dynamics e+ = Phi (I - L C) e (to 1e-6 of |e|; measured
    2e-9), and the force error K e it would cause falls below 1e-5 of its peak within 0.7 s
    (measured 6e-7: what remains is the slow common-velocity mode, see docs/control.md)."""
    car, dt = VEHICLE.car, 5e-4
    observer = KalmanObserver(car, 0.05, 5e-4, default_road_intensity())

    class Probe:
        output = "force"

        def reset(self, nsim, dt):
            self.passive = PassiveDamper(1500.0)
            observer.reset(nsim, dt)
            self.error = []

        def __call__(self, obs):
            truth = np.stack([obs.body_velocity, obs.wheel_velocity, obs.suspension_deflection,
                              obs.tire_deflection])
            self.error.append((observer.estimate(obs) - truth)[:, 0])
            force = self.passive(obs)
            observer.applied(force)
            return force

        def describe(self):
            return {"controller": "probe"}

    probe = Probe()
    run(probe, RunConfig(duration=1.5, warmup=0.0), VEHICLE, road=_bump_road())
    error = np.array(probe.error)
    flat = int(0.35 / dt)  # the bump is under the patch from 0.25 to 0.30 s at 20 m/s
    dynamics = observer._step[:, :4]
    predicted = error[flat:-1] @ dynamics.T
    relative = np.max(np.abs(error[flat + 1:] - predicted), axis=1) / np.max(np.abs(error[flat:-1]), axis=1)
    assert np.max(relative) < 1e-6
    k = lqr_gain(car, *PAPER.values())[0][0]
    force_error = np.abs(error @ k)
    assert force_error[int(1.0 / dt):].max() < 1e-5 * force_error.max()


def test_kalman_lqr_reads_only_what_a_car_measures():
    """Catches an observer-based law that reads the privileged body position or road height (the
    tire deflection it is meant to estimate): its commands do not depend on them, step after step;
    the full-state LQR's do."""
    rng = np.random.default_rng(2)
    runs = {}
    for name in ("lqr-kalman", "lqr-paper"):
        for variant in range(2):
            law = make_controller(name, vehicle=VEHICLE)
            law.reset(6, 5e-4)
            noise = np.random.default_rng(3)
            commands = []
            for _ in range(5):
                obs = _observation(noise, 6)
                obs.body_position = rng.normal(0, 0.02, 6)
                obs.road_height = rng.normal(0, 0.02, 6)
                commands.append(law(obs).copy())
            runs[name, variant] = np.array(commands)
    np.testing.assert_array_equal(runs["lqr-kalman", 0], runs["lqr-kalman", 1])
    assert not np.array_equal(runs["lqr-paper", 0], runs["lqr-paper", 1])
    assert np.any(runs["lqr-kalman", 0] > 0)


# -- every new law --------------------------------------------------------------------------------
ALTERNATIVE = {
    "add": {"c_min": [0.0, 300.0, 0.0], "c_max": [1500.0, 4000.0, 1500.0]},
    "sh-add": {"alpha": [12.0, 5.0, 12.0], "c_max": [1000.0, 3000.0, 1000.0]},
    "lqr-preview": {"horizon": [0.1, 0.0, 0.1], "q1": [3.157e6, 1.0e6, 3.157e6]},
    "lqr-kalman": {"q1": [3.157e6, 1.0e6, 3.157e6], "q2": [2.931e7, 1.0e6, 2.931e7]},
}


@pytest.mark.parametrize("name", NEW_LAWS)
def test_batch_equals_single_for_the_new_laws(name):
    """Catches a law that mixes simulations (a filter state or preview row applied to the wrong
    car), keeps state across runs, or depends on the batch width: simulation 1 of a batch with
    per-simulation parameters equals a single run with its set, bit for bit, and again after a
    reset; the semi-active guarantees hold at every step (with a 5 ms MR lag)."""
    vehicle = VehicleParams(elemrd=ElemrdParams(mr_time_constant=0.005))
    arrays = {k: np.array(v) for k, v in ALTERNATIVE[name].items()}
    batch = run_batch(make_controller(name, vehicle=vehicle, **arrays), SHORT, vehicle,
                      seeds=[3, 7, 7], record=True)
    single = make_controller(name, vehicle=vehicle, **{k: v[1] for k, v in ALTERNATIVE[name].items()})
    one = run(single, SHORT, vehicle)
    again = run(single, SHORT, vehicle)
    for key, values in one.log.items():
        np.testing.assert_array_equal(batch.log[key][:, 1], values[:, 0], err_msg=key)
        np.testing.assert_array_equal(again.log[key], values, err_msg=key)
    assert not np.array_equal(batch.log["coil_current"][:, 1], batch.log["coil_current"][:, 2])
    log = batch.log
    assert np.all(log["force_mr"] * log["suspension_velocity"] >= 0.0)
    assert np.all((log["coil_current"] >= 0.0) & (log["coil_current"] <= vehicle.elemrd.max_current))
    assert np.any(log["coil_current"] > 0.1)
    assert batch.summary(1)["controller"]["controller"] == name
    json.dumps(batch.summary(1)["controller"])


def test_new_laws_are_not_taken_for_linear_feedback():
    """Catches `regen-mj response --method exact` computing the plain LQR's exact response for a
    preview or observer-based law (their names start with lqr): none is a linear state feedback."""
    from regen_mj.response import linear_gain
    from regen_mj.sensors import Sensed, SensorSpec

    for name in NEW_LAWS:
        assert linear_gain(make_controller(name, vehicle=VEHICLE, active=True)) is None, name
    sensed = Sensed(make_controller("lqr", vehicle=VEHICLE, active=True), SensorSpec(latency=1e-3))
    assert linear_gain(sensed) is None


@pytest.mark.parametrize("argv, match", [
    # an ideal force law has no ELEMRD for the plugin to run (Python laws of the current run on it)
    (["--controller", "skyhook", "--active", "--engine", "native"], "outputs a force and has no native law"),
    (["--controller", "lqr", "--sensor-noise", "tire_deflection=0.1"], "channel 'tire_deflection'"),
    (["--controller", "lqr", "--sensor-noise", "body_acceleration"], "CHANNEL=VALUE"),
    (["--controller", "lqr", "--sensor-latency", "0.0007"], "whole number of steps"),
    (["--controller", "lqr", "--sensor-rate", "1500"], "whole number of steps"),
    (["--controller", "add", "--c-min", "900", "--c-max", "800"], "c_min <= c_max"),
    (["--controller", "lqr-preview", "--horizon", "3"], "horizon"),
    (["--controller", "skyhook", "--horizon", "0.1"], "does not take --horizon"),
    (["--model", "full_car", "--controller", "full-car-lqr", "--sensor-latency", "0.001"], "--sensor-*"),
    # a controller that would never get a measurement in the 1 s run (ran as 0 A, exit 0)
    (["--controller", "skyhook", "--sensor-latency", "1.5"], "--sensor-latency 1.5 s: accepted is less than"),
    (["--controller", "skyhook", "--sensor-rate", "0.5"], "--sensor-rate 0.5 Hz: its period 2 s is not shorter"),
])
def test_cli_refuses_what_cannot_run(argv, match, capsys):
    """Catches a python-only law or a sensor option silently run on the native engine (or falling
    back), and bad law or sensor options run anyway: exit 2, one line, no traceback."""
    assert cli.main(["run", "--duration", "1", "--warmup", "0", *argv]) == 2
    captured = capsys.readouterr()
    assert match in captured.err and captured.out == "" and "Traceback" not in captured.err
    assert len(captured.err.strip().splitlines()) == 1


def test_cli_runs_the_new_laws_with_options(capsys):
    """Catches a per-law option or a sensor option that does not reach the controller: the JSON
    names what ran, and the default engine for a python-only law is python."""
    for argv, check in [
        (["--controller", "sh-add", "--alpha", "10", "--c-max", "2000"],
         lambda c: c["alpha"] == 10.0 and c["c_max"] == 2000.0),
        (["--controller", "lqr-preview", "--horizon", "0.05", "--preview-step", "0.002"],
         lambda c: c["horizon"] == 0.05 and c["preview_step"] == 0.002),
        (["--controller", "lqr-kalman", "--accel-noise", "0.1"], lambda c: c["accel_noise"] == 0.1),
        (["--controller", "skyhook", "--sensor-noise", "body_velocity=0.01", "--sensor-rate", "500",
          "--sensor-latency", "0.002", "--engine", "python"],
         lambda c: c["sensors"] == {"noise": {"body_velocity": 0.01}, "bias": {}, "sample_rate": 500.0,
                                    "latency": 0.002, "seed": 0}),
    ]:
        assert cli.main(["run", "--duration", "0.5", "--warmup", "0", "--json", *argv]) == 0
        out = json.loads(capsys.readouterr().out)
        assert check(out["controller"]), out["controller"]
        assert math.isfinite(out["sma_rms"])


def test_tune_spaces_of_the_new_laws():
    """Catches a search space the law refuses at its corners (a candidate NSGA-II may draw), or a
    tune that evaluates outside its bounds: each law builds at the all-low and all-high corners,
    and a one-generation tune of sh-add draws only in-bounds candidates."""
    from regen_mj.tune import TUNABLE, search_space, tune

    for name in NEW_LAWS:
        assert name in TUNABLE
        space = search_space(name, VEHICLE)
        corners = {p.name: np.array([p.low, p.high]) for p in space.parameters}
        law = space.build(corners, VEHICLE)
        law.reset(2, 5e-4)
    space = search_space("sh-add", VEHICLE)
    result = tune("sh-add", RunConfig(duration=1.5, warmup=0.5), VEHICLE, pop=4, gens=1, seed=2, progress=False)
    history = np.asarray(result.history_params)
    for j, p in enumerate(space.parameters):
        assert np.all((history[:, j] >= p.low) & (history[:, j] <= p.high)), p.name


def test_kalman_lqr_refuses_the_bouc_wen_mr_law():
    """Catches a Kalman LQR silently fed the Bingham force on a Bouc-Wen vehicle (its known input
    would be up to about 2 y wrong after every velocity reversal, biasing the estimate)."""
    from regen_mj.controllers.kalman import KalmanLQR
    from regen_mj.params import load_vehicle

    with pytest.raises(ParameterError, match="bouc-wen"):
        KalmanLQR(load_vehicle("hysteresis"))
    KalmanLQR(load_vehicle("paper"))  # the Bingham law is accepted
