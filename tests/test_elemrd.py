"""The ELEMRD force law and the virtual bench rig.

The rig numbers are compared with the prototype's bench record read from the paper's reference
file. Note what they can and cannot show: C1(I) and ke(x) are *identified* from those same bench
points (`regen_mj.elemrd.identify_*`), so agreement there checks that the identification, the
full force law (regularised sign, cogging, generator) and the rig's read-out work together, not
that the model predicts the prototype. The law's physical properties are checked separately.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from regen_mj.elemrd import Elemrd, identify_back_emf, identify_yield_force
from regen_mj.params import BenchRecord, ElemrdParams, ParameterError
from regen_mj.rig import run_rig

TOLERANCE = 0.05  # the acceptance band against the prototype


def _report(label: str, ours: float, paper: float) -> float:
    error = ours / paper - 1.0
    print(f"{label}: ours {ours:.4g}, paper {paper:.4g}, {100 * error:+.2f} %")
    return error


def test_rig_reproduces_bench_peak_forces(reference):
    """Catches a wrong C1(I) identification, sign regularisation that eats the yield force at the
    bench velocity, cogging that is not zero at mid-stroke, or a rig that reads the wrong point."""
    bench = reference["elemrd"]["bench_damping"]
    params = ElemrdParams().with_load(math.inf)  # the damping test ran with the generator open
    for current, paper in zip(bench["current"], bench["peak_force"]):
        result, _ = run_rig(params, current=current, frequency=bench["frequency"],
                            amplitude=bench["amplitude"])
        assert abs(_report(f"peak force {current} A", result.force_peak, paper)) <= TOLERANCE
        # The loop's maximum includes the cogging ripple, never more than its peak above the
        # peak-velocity force.
        assert result.force_peak <= result.force_max <= result.force_peak + params.cogging_force_peak


def test_rig_reproduces_no_load_emf_and_power(reference):
    """Catches a wrong ke(x) identification or a no-load power that is not emf_rms^2 / R0."""
    regen = reference["elemrd"]["bench_regeneration"]
    params = ElemrdParams().with_load(math.inf)
    for amplitude, emf, power in zip(regen["amplitude"], regen["emf_rms"], regen["power_noload"]):
        result, _ = run_rig(params, current=0.0, frequency=regen["frequency"], amplitude=amplitude)
        assert abs(_report(f"EMF {amplitude} m", result.emf_rms, emf)) <= TOLERANCE
        assert abs(_report(f"no-load power {amplitude} m", result.power_noload, power)) <= TOLERANCE
        assert result.power_load_mean == 0.0


def test_viscous_coefficient_matches_zero_current_bench_point(reference):
    """Catches Table 7's C0 drifting away from the 0 A bench point it was derived from."""
    bench = reference["elemrd"]["bench_damping"]
    v_peak = 2 * math.pi * bench["frequency"] * bench["amplitude"]
    assert ElemrdParams().viscous_damping * v_peak == pytest.approx(bench["peak_force"][0], rel=0.01)


def test_identified_shapes_are_physical():
    """Catches a C1 table that is negative or non-monotone, or a ke(x) that is not even with its
    peak at mid-stroke (the bench EMF falls with amplitude)."""
    params = ElemrdParams()
    currents, c1 = identify_yield_force(params)
    assert c1[0] == 0.0 and np.all(np.diff(c1) >= 0)
    ke_peak, half_period = identify_back_emf(params)
    assert ke_peak > 0 and half_period > max(params.bench.emf_amplitude)
    law = Elemrd(params)
    x = np.linspace(-0.01, 0.01, 101)
    np.testing.assert_allclose(law.back_emf_coefficient(x), law.back_emf_coefficient(-x))
    assert np.argmax(law.back_emf_coefficient(x)) == 50
    # A constant ke would give EMF proportional to amplitude; the bench gave less than double.
    assert identify_back_emf(dataclasses.replace(params, bench=BenchRecord(emf_rms=(11.3, 22.0))))[1] > half_period


def test_identification_rejects_impossible_bench_data():
    """Catches a silent fit to EMF readings no cosine ke(x) can produce (EMF more than linear)."""
    with pytest.raises(ParameterError, match="ratio"):
        identify_back_emf(ElemrdParams(bench=BenchRecord(emf_rms=(11.3, 30.0))))


def test_current_inverse():
    """Catches a current map that does not invert C1(I) (the semi-active layer relies on it)."""
    law = Elemrd()
    currents = np.linspace(0.0, law.params.max_current, 37)
    np.testing.assert_allclose(law.yield_force(law.current_for_yield_force(law.yield_force(currents))),
                               law.yield_force(currents), atol=1e-9)
    assert law.yield_force(5.0) == law.yield_force(law.params.max_current)  # clipped, not extrapolated
    assert law.yield_force(-1.0) == 0.0


def _random_states(n: int = 20000, seed: int = 3):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-0.06, 0.06, n), rng.normal(0.0, 0.5, n), rng.uniform(0.0, 1.5, n))


@pytest.mark.parametrize("load", [math.inf, 11.5, 3.0])
def test_force_law_parts(load):
    """Catches a hot-path force that differs from the sum of its parts, a damping part that injects
    energy, or an electrical power balance that does not close (Fe v = i^2 (Ra + R0))."""
    law = Elemrd(ElemrdParams().with_load(load))
    x, v, current = _random_states()
    yield_force = law.yield_force(current)
    out = law.evaluate(x, v, yield_force, current)
    np.testing.assert_allclose(law.force(x, v, yield_force), out.force, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(out.force,
                               out.force_viscous + out.force_mr + out.force_em + out.force_cogging)
    for part in (out.force_viscous, out.force_mr, out.force_em):
        assert np.all(part * v >= 0)
    np.testing.assert_allclose(out.force_em * v, out.power_load + out.power_copper, rtol=1e-12, atol=1e-12)
    force_mr, force_em, power_load = law.damping_parts(x, v, yield_force)
    np.testing.assert_allclose(force_mr, out.force_mr, rtol=1e-12)
    np.testing.assert_allclose(force_em, out.force_em, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(power_load, out.power_load, rtol=1e-12, atol=1e-12)
    if math.isinf(load):
        assert np.all(out.force_em == 0) and np.all(out.generator_current == 0)
    np.testing.assert_allclose(out.power_coil, current**2 * law.params.excitation_coil_resistance)


def test_matched_load_splits_power_evenly():
    """Catches Ra and R0 swapped in the load / copper split."""
    law = Elemrd(ElemrdParams())  # Ra = R0 = 11.5 ohm
    x, v, current = _random_states(100)
    out = law.evaluate(x, v, law.yield_force(current), current)
    np.testing.assert_allclose(out.power_load, out.power_copper)


def test_cogging_is_conservative():
    """Catches a cogging force that does net work over a slot pitch (it must come from a potential)."""
    law = Elemrd()
    x = np.linspace(0.0, law.params.slot_pitch, 20001)
    work = np.trapezoid(law.cogging_force(x), x)
    assert abs(work) < 1e-9 * law.params.cogging_force_peak * law.params.slot_pitch
    assert np.max(np.abs(law.cogging_force(x))) == pytest.approx(law.params.cogging_force_peak, rel=1e-6)
    assert law.cogging_force(0.0) == 0.0


def test_rig_rejects_bad_input():
    """Catches a rig that silently accepts currents beyond the MR limit or a zero stroke."""
    with pytest.raises(ParameterError, match="current"):
        run_rig(ElemrdParams(), current=2.0, frequency=5.0, amplitude=0.01)
    with pytest.raises(ParameterError, match="amplitude"):
        run_rig(ElemrdParams(), current=0.0, frequency=5.0, amplitude=0.0)


def test_metrics_helpers():
    """Catches a psi with the weights swapped or a PSD normalisation off by the one-sided factor."""
    from regen_mj.metrics import psi, welch_psd

    assert psi(0.9, 1.1, 1.0, 1.0) == pytest.approx(0.65 * 0.1 - 0.35 * 0.1)
    dt, amplitude = 1e-3, 0.3
    t = np.arange(200_000) * dt
    freq, power = welch_psd(amplitude * np.sin(2 * np.pi * 2.0 * t), dt)
    assert np.trapezoid(power, freq) == pytest.approx(amplitude**2 / 2, rel=0.02)
    assert freq[np.argmax(power)] == pytest.approx(2.0, abs=0.06)
