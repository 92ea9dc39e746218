"""The project's promises about itself: README commands, CI script, experiments that run."""

from __future__ import annotations

import re
import runpy
import sys

from conftest import REPO


def _readme_commands() -> list[str]:
    text = (REPO / "README.md").read_text()
    return re.findall(r"```sh\n(python3 -m venv .+?)\n```", text)


def test_readme_starts_with_the_two_commands():
    """Catches a README whose setup commands drifted from what CI runs."""
    main_job, tests = _readme_commands()[:2]
    assert "regen-mj" in main_job and "pytest" in tests
    ci = (REPO / ".ci" / "run").read_text()
    assert tests in ci, ".ci/run must run the README's test command"


def test_passive_validation_experiment_quick(capsys, monkeypatch):
    """Catches the README's validation experiment rotting."""
    monkeypatch.setattr(sys, "argv", ["passive_validation.py", "--quick"])
    runpy.run_path(str(REPO / "experiments" / "passive_validation.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "| SMA RMS [m/s^2] |" in out and "Lyapunov" in out
