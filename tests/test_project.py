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


def _declared_requirements() -> list:
    """Every requirement of pyproject.toml: the install's and each extra's (self-references dropped)."""
    import tomllib

    from packaging.requirements import Requirement

    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    lines = list(project["dependencies"])
    for extra in project["optional-dependencies"].values():
        lines += extra
    return [r for r in map(Requirement, lines) if r.name != project["name"]]


def test_ci_constraints_pin_every_declared_dependency_inside_its_range():
    """Catches a `.ci/constraints.txt` (the last green versions, REGEN_MJ_CI_PINNED=1 .ci/run)
    that drifted from pyproject.toml: a dependency added without a pin, or a pin outside the range
    the package declares, which pip would refuse (or silently satisfy differently)."""
    from packaging.utils import canonicalize_name

    pins = {}
    for line in (REPO / ".ci" / "constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, pinned = line.partition("==")
            assert pinned, f"constraints line {line!r} is not NAME==VERSION"
            pins[canonicalize_name(name)] = pinned
    declared = _declared_requirements()
    assert len(declared) >= 10
    for requirement in declared:
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{requirement.name} is declared in pyproject.toml but not pinned in .ci/constraints.txt"
        assert requirement.specifier.contains(pins[name], prereleases=True), (
            f"{requirement.name}=={pins[name]} in .ci/constraints.txt is outside pyproject.toml's {requirement}")
    assert "REGEN_MJ_CI_PINNED" in (REPO / ".ci" / "run").read_text()
