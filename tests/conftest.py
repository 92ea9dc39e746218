"""Shared fixtures: the paper's published numbers, read from ../shared/reference/wei2025.toml."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def reference_path() -> Path | None:
    """The paper's numbers: $REGEN_MJ_REFERENCE, else ../shared/reference/wei2025.toml."""
    env = os.environ.get("REGEN_MJ_REFERENCE")
    candidates = [Path(env)] if env else []
    candidates.append(REPO.parent / "shared" / "reference" / "wei2025.toml")
    # A clone made elsewhere on the project's machines (CI) still finds the workplace's copy.
    candidates.append(Path("/work/shared/reference/wei2025.toml"))
    for path in candidates:
        if path.is_file():
            return path
    return None


@pytest.fixture(scope="session")
def reference() -> dict:
    path = reference_path()
    if path is None:
        pytest.skip("the paper's reference numbers (../shared/reference/wei2025.toml) are not here")
    return tomllib.loads(path.read_text())
