"""The blocks' fmi2GetReal/fmi2SetReal by attribute name (pythonfmu_block_support) against
pythonfmu's own generic ones, on the slave objects themselves (no FMI in between)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
from pythonfmu import Fmi2Slave, Real

BLOCKS_DIR = Path(__file__).resolve().parents[4] / "blocks"


@pytest.fixture
def make_slave(monkeypatch):
    monkeypatch.syspath_prepend(str(BLOCKS_DIR))

    def make(name: str):
        cls = getattr(importlib.import_module(name), name)
        slave = cls(instance_name=name, resources=str(BLOCKS_DIR), logger=None, visible=False)
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
        return slave

    return make


@pytest.mark.parametrize("name", ["Sine", "FirstOrder", "Rio", "Swimmer", "Swimmer4", "Swimmer5"])
def test_reading_and_writing_by_name_matches_pythonfmu(make_slave, name):
    slave = make_slave(name)
    real = [vr for vr, var in slave.vars.items() if isinstance(var, Real)]
    inputs = [vr for vr in real if slave.vars[vr].causality.name == "input"]
    for k, vr in enumerate(inputs):  # a step with non-zero inputs, so outputs move off their start
        slave.set_real([vr], [1e-5 * (k + 1)])
    slave.do_step(0.0, 1e-2)
    assert slave.get_real(real) == Fmi2Slave.get_real(slave, real)
    assert slave.get_real(list(reversed(real))) == Fmi2Slave.get_real(slave, list(reversed(real)))
    assert slave.get_real([]) == []
    values = [0.25 + k for k in range(len(inputs))]
    slave.set_real(inputs, values)
    assert Fmi2Slave.get_real(slave, inputs) == values


@pytest.mark.parametrize("name", ["Swimmer", "Rio"])
def test_a_reference_that_is_not_a_real_is_refused_as_pythonfmu_does(make_slave, name):
    slave = make_slave(name)
    other = [vr for vr, var in slave.vars.items() if not isinstance(var, Real)] or [len(slave.vars) + 7]
    for call in (lambda: slave.get_real(other), lambda: slave.set_real(other, [1.0])):
        with pytest.raises((TypeError, KeyError)):  # pythonfmu: TypeError for a Boolean, KeyError for an unknown
            call()
    with pytest.raises(TypeError, match="valueReference"):
        slave.get_real(other)
