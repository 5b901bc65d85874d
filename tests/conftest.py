"""Session fixtures shared by every test module."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestrator.build import build_blocks


@pytest.fixture(scope="session")
def built_fmus() -> dict[str, Path]:
    """{block name: FMU path} for the project's blocks/, built into the project's fmus/ (only what
    is missing or stale is rebuilt; scenario files refer to these paths)."""
    return {outcome.name: outcome.path for outcome in build_blocks()}
