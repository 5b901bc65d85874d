"""Units in modelDescription.xml: each Real carries the unit its description names, declared in
<UnitDefinitions> with SI base-unit exponents (pythonfmu itself writes no units). The generic
blocks' signal ports (Sine's y, FirstOrder's u and y) declare none, so they connect to any unit."""

import re

import pytest
from fmpy import read_model_description

from orchestrator.build.model_description import _unit_element

BASES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@pytest.mark.parametrize("name", ["Sine", "FirstOrder", "Rio", "Swimmer", "Swimmer4", "Swimmer5"])
def test_every_real_carries_the_unit_of_its_description(built_fmus, name):
    md = read_model_description(str(built_fmus[name]))
    defined = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type != "Real":
            continue
        stated = re.search(r"\[([^\]]+)\]", v.description)  # none: a generic port, declared without a unit
        assert v.unit == (None if stated is None or stated.group(1) == "1" else stated.group(1)), v.name
        assert v.unit is None or v.unit in defined


def test_swimmer_units_have_their_si_exponents(built_fmus):
    md = read_model_description(str(built_fmus["Swimmer"]))
    exponents = {u.name: {b: getattr(u.baseUnit, b) for b in BASES if getattr(u.baseUnit, b)}
                 for u in md.unitDefinitions}
    assert exponents["N.m"] == {"kg": 1, "m": 2, "s": -2}  # torque
    assert exponents["N.m/rad"] == {"kg": 1, "m": 2, "s": -2, "rad": -1}  # joint stiffness
    assert exponents["kg/(m.s)"] == {"kg": 1, "m": -1, "s": -1}  # dynamic viscosity
    assert exponents["kg/m3"] == {"kg": 1, "m": -3}
    assert exponents["m/s"] == {"m": 1, "s": -1}


def test_unknown_symbols_are_declared_without_base_units():
    assert _unit_element("furlong/s") == '<Unit name="furlong/s"/>'
    assert _unit_element("g") == '<Unit name="g"><BaseUnit kg="1" factor="0.001"/></Unit>'
