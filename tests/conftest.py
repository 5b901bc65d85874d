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


@pytest.fixture(scope="session")
def c_fmus() -> dict[str, Path]:
    """{name: FMU path} of the C conformance FMUs (tests/fixtures/c_fmus), built into build/c_fmus/
    (cached on the hash of their sources)."""
    import shutil
    import sys

    from tests.fixtures.c_fmus.build import build_all
    from tests.fixtures.paths import ROOT

    if shutil.which("gcc") is None or not sys.platform.startswith("linux"):
        pytest.skip("the C conformance FMUs need gcc and are built for linux64 only")
    return build_all(ROOT / "build" / "c_fmus")
