"""Shared fixtures: the paper's published numbers, read from the package's own data file."""

from __future__ import annotations

from pathlib import Path

import pytest

from regen_mj.reference import load_reference

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def reference() -> dict:
    """The shipped `regen_mj/data/wei2025.toml` (a missing or malformed file fails, never skips)."""
    return load_reference()


def default_sigint() -> None:
    """``preexec_fn`` for a child that a test interrupts with SIGINT: restore its default action.

    A parent that ignores SIGINT (nohup, some CI runners) passes SIG_IGN on to every child across
    exec, so the child's Python never installs its Ctrl-C handler and the signal does nothing.
    Catches nothing itself; without it the Ctrl-C tests fail only under such a parent."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)


def assert_same_roots(actual, expected, rtol: float = 1e-8) -> None:
    """Two sets of complex roots (poles, eigenvalues) are equal as multisets, to ``rtol`` of the
    largest magnitude: each root is paired with its nearest partner (an optimal assignment), so
    the order of a conjugate pair, which `np.sort_complex` decides from real parts that may
    differ at 1e-13, cannot fail the comparison."""
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    a, b = np.asarray(actual, complex).ravel(), np.asarray(expected, complex).ravel()
    assert a.shape == b.shape, (a, b)
    distance = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(distance)
    scale = max(float(np.max(np.abs(b))), np.finfo(float).tiny)
    worst = float(np.max(distance[rows, cols]))
    assert worst <= rtol * scale, f"roots differ by {worst:.3g} (> {rtol:g} x {scale:.3g}): {a} vs {b}"


def assert_view_serves_and_ends_on_ctrl_c(*args: str) -> None:
    """``regen-mj ARGS`` prints a 127.0.0.1 URL that serves meshcat; Ctrl-C ends it with status
    130, one line "regen-mj: interrupted" and no traceback, and the server goes with it."""
    import re
    import signal
    import subprocess
    import sys
    import urllib.request

    proc = subprocess.Popen([sys.executable, "-P", "-m", "regen_mj.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint)
    try:
        url = None
        for line in proc.stdout:
            match = re.search(r"(http://\S+)", line)
            if match:
                url = match.group(1)
                break
        assert url is not None and url.startswith("http://127.0.0.1:")
        assert "MeshCat" in urllib.request.urlopen(url, timeout=30).read().decode()
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert "Traceback" not in err and err.strip().splitlines()[-1] == "regen-mj: interrupted"
    with pytest.raises(OSError):  # the server went with it
        urllib.request.urlopen(url, timeout=5)


def pytest_configure(config):
    """The suite tests the installed package (its compiled parts and package data), not the source
    folder: `python -P -m pytest` keeps the checkout off sys.path."""
    import regen_mj

    if Path(regen_mj.__file__).resolve().parent == REPO / "regen_mj":
        raise pytest.UsageError(
            "regen_mj was imported from the source folder; install it (pip install '.[test]') and "
            "run the tests with `python -P -m pytest` so the installed package is tested")


# The packages whose releases have changed this suite's results before (pole ordering in scipy,
# MuJoCo's C API, numpy's printing): shown in the header so a CI log says which versions it ran.
REPORTED_PACKAGES = ("mujoco", "dm-control", "numpy", "scipy", "control", "pymoo", "mcap", "meshcat")


def pytest_report_header(config):
    """One header line with the versions pip resolved (CI tests the open ranges of pyproject.toml;
    `.ci/constraints.txt` pins the last green set, docs/ci.md)."""
    from importlib.metadata import PackageNotFoundError, version

    def of(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "absent"

    return "regen-mj dependencies: " + ", ".join(f"{name} {of(name)}" for name in REPORTED_PACKAGES)
