"""fmi2DoStep's noSetFMUStatePriorToCurrentPoint (FMI 2.0 section 4.2.2): true tells the FMU that
no state before the step's end will be set again, so it may drop what a rollback needs. The
master says true only on paths that never take a step back: fixed steps without the quadratic
extrapolation's corrector."""

from __future__ import annotations

import pytest

from orchestrator.fmi.instance import FmuInstance
from orchestrator.master import run
from tests.fixtures.c_fmus.scenarios import scenario


@pytest.fixture
def flags(monkeypatch) -> list[int]:
    seen: list[int] = []
    original = FmuInstance.stepper

    def spied(self):
        step = original(self)

        def recorded(t, h, no_set_prior):
            seen.append(int(no_set_prior))
            return step(t, h, no_set_prior)
        return recorded

    monkeypatch.setattr(FmuInstance, "stepper", spied)
    return seen


@pytest.mark.parametrize(("settings", "expected"), [
    ({}, {1}), ({"extrapolation": 1}, {1}), ({"algorithm": "jacobi"}, {1}),
    ({"tolerance": 1e-6}, {0}),  # step-size control rolls steps back
    ({"extrapolation": 2}, {0}),  # the corrector redoes the first step from saved states
])
def test_the_flag_is_true_only_where_no_step_is_taken_back(c_fmus, tmp_path, flags, settings, expected):
    components = {"a": (c_fmus["LinearSystem"], {"x_start": 1.0, "u": 0.0}), "b": (c_fmus["LinearSystem"], {})}
    result = run(scenario(tmp_path, components, ["a.y -> b.u"], stop=0.5, step=0.1, settings=settings))
    assert result.stopped is None and flags
    assert set(flags) == expected
