"""Two-track roads: each track has the ISO 8608 PSD, and the left/right coherence is the model's."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

from regen_mj.params import ParameterError
from regen_mj.road import RoadSpec, generate_profile, target_psd
from regen_mj.road_tracks import (COHERENCE_PARAMETERS, coherence_function, generate_tracks)

LENGTH, SPACING, TRACK = 8000.0, 0.05, 1.5  # 160 000 samples: about 300 Welch segments of 1024
FS = 1.0 / SPACING  # samples per metre: frequencies below are spatial, cycles/m
BAND = (0.04, 1.0)  # [1/m]: above the lowest Welch bins, below where the coherence is ~0


@pytest.mark.parametrize("generator", ["filtered", "spectral"])
def test_iso_coherence_matches_the_model(generator):
    """Catches a coherence imposed wrongly (phase blending, the square of gamma where gamma is
    meant, the wrong track width or frequency unit): scipy's magnitude-squared coherence of the
    two tracks is gamma(n)^2 of the Loehe-Zehelein model. Measured: bias +0.011 (the estimator's
    own positive bias at ~300 segments), largest bin error 0.045."""
    spec = RoadSpec(generator=generator)
    tracks = generate_tracks(spec, LENGTH, SPACING, np.random.default_rng(1), coherence="iso", track=TRACK)
    n, msc = scipy.signal.coherence(tracks.left.heights, tracks.right.heights, fs=FS, nperseg=1024)
    band = (n >= BAND[0]) & (n <= BAND[1])
    model = coherence_function(spec, n[band], TRACK) ** 2
    assert model.max() > 0.8 and model.min() < 0.01  # the band spans the model's whole range
    error = msc[band] - model
    assert abs(error.mean()) < 0.02
    assert np.abs(error).max() < 0.08


@pytest.mark.parametrize("generator", ["filtered", "spectral"])
def test_each_track_has_the_iso_psd(generator):
    """Catches an amplitude error in the correlated synthesis (the right track is a mixture of two
    draws and must keep the PSD): Welch of each track, in octaves from 0.08 /m (at least four
    bins each; about 300 segments give each bin 5-6 % scatter, so an octave 1.5-3 %), within 8 % of
    target_psd, and within 3 % over 0.04-2 /m."""
    spec = RoadSpec(generator=generator)
    tracks = generate_tracks(spec, LENGTH, SPACING, np.random.default_rng(2), coherence="iso", track=TRACK)
    for track in (tracks.left, tracks.right):
        n, psd = scipy.signal.welch(track.heights, fs=FS, nperseg=1024)
        band = (n >= BAND[0]) & (n <= 2.0)
        ratio = psd[band] / target_psd(spec, n[band])
        assert abs(ratio.mean() - 1.0) < 0.03
        edges = 0.08 * 2.0 ** np.arange(0, 6)
        for lo, hi in zip(edges[:-1], edges[1:]):
            octave = (n[band] >= lo) & (n[band] < hi)
            assert abs(ratio[octave].mean() - 1.0) < 0.08, (lo, hi)


def test_full_and_none_reuse_the_quarter_car_generator():
    """Catches "full" tracks that are not identical, and a left track that is not the quarter
    car's road for the same seed (the decoupling tests compare the two cars on it)."""
    spec = RoadSpec()
    quarter = generate_profile(spec, 500.0, 0.01, np.random.default_rng(4))
    full = generate_tracks(spec, 500.0, 0.01, np.random.default_rng(4), coherence="full")
    none = generate_tracks(spec, 500.0, 0.01, np.random.default_rng(4), coherence="none")
    np.testing.assert_array_equal(full.left.heights, quarter.heights)
    np.testing.assert_array_equal(full.right.heights, quarter.heights)
    np.testing.assert_array_equal(none.left.heights, quarter.heights)
    assert not np.array_equal(none.right.heights, quarter.heights)


def test_independent_tracks_are_incoherent():
    spec = RoadSpec(generator="spectral")
    tracks = generate_tracks(spec, LENGTH, SPACING, np.random.default_rng(5), coherence="none")
    n, msc = scipy.signal.coherence(tracks.left.heights, tracks.right.heights, fs=FS, nperseg=1024)
    band = (n >= BAND[0]) & (n <= BAND[1])
    assert msc[band].mean() < 0.01  # the estimator's bias for ~300 segments is about 0.003


def test_same_seed_same_bits_and_errors():
    spec = RoadSpec()
    a = generate_tracks(spec, 200.0, 0.05, np.random.default_rng(9))
    b = generate_tracks(spec, 200.0, 0.05, np.random.default_rng(9))
    np.testing.assert_array_equal(a.left.heights, b.left.heights)
    np.testing.assert_array_equal(a.right.heights, b.right.heights)
    assert a.left.nx == generate_profile(spec, 200.0, 0.05, np.random.default_rng(0)).nx
    with pytest.raises(ParameterError, match="accepted are iso, none, full"):
        generate_tracks(spec, 200.0, 0.05, np.random.default_rng(9), coherence="partial")
    with pytest.raises(ParameterError, match="classes A, B, C, D, E"):
        generate_tracks(RoadSpec(road_class="F"), 200.0, 0.05, np.random.default_rng(9))
    with pytest.raises(ParameterError, match="track"):
        coherence_function(spec, 0.1, -1.0)


def test_coherence_function_closed_form():
    """gamma = [1 + (2 pi n B / omega_p)^2]^-p: 1 at n = 0, 2^-p where 2 pi n B = omega_p."""
    spec = RoadSpec(road_class="C")
    omega_p, p = COHERENCE_PARAMETERS["C"]
    assert coherence_function(spec, 0.0, TRACK) == 1.0
    n_p = omega_p / (2.0 * math.pi * TRACK)
    assert coherence_function(spec, n_p, TRACK) == pytest.approx(2.0**-p, rel=1e-14)
