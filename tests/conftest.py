"""Session fixtures shared by every test module."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def built_fmus() -> dict[str, Path]:
    """{block name: FMU path} of the antiresonance FMU library, built into the checkout's fmus/
    (only what is missing or stale is rebuilt; scenario files name these FMUs as @antiresonance/X.fmu)."""
    from antiresonance.fmu_library import library

    return {outcome.name: outcome.path for outcome in library().build_all()}
