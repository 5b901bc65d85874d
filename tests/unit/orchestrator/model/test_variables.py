"""The FMI 2.0 rules on what a scenario may set and connect (model/variables.py), on variables
as a modelDescription declares them."""

from __future__ import annotations

import pytest

from orchestrator.model.fmu import Variable
from orchestrator.model.variables import connection_type_problem, start_value_problem, variable_value


def var(causality="output", variability="continuous", initial="calculated", type_="Real", **more) -> Variable:
    return Variable("v", 0, type_, causality, variability, "", None, initial, **more)


@pytest.mark.parametrize("variable, allowed", [
    (var("input", initial=None), True),
    (var("parameter", "fixed", "exact"), True),
    (var("output", initial="exact"), True),
    (var("local", initial="approx"), True),
    (var("calculatedParameter", "fixed", "approx"), True),
    (var("output"), False),
    (var("calculatedParameter", "fixed", "calculated"), False),
    (var("output", "constant", "exact"), False),
    (var("independent", initial=None), False),
])
def test_start_values_follow_causality_variability_and_initial(variable, allowed):
    assert (start_value_problem("c", variable) is None) is allowed


def test_bounds_of_reals_and_integers_and_the_int32_range():
    bounded = var("parameter", "fixed", "exact", minimum="-1.5", maximum="2")
    assert variable_value(bounded, 2.0) == (None, 2.0)
    assert variable_value(bounded, 2.0000001)[0] == "= 2.0000001 is above its max 2 (modelDescription)"
    assert variable_value(bounded, -1.5) == (None, -1.5)
    integer = var("parameter", "fixed", "exact", "Integer")
    assert variable_value(integer, 2**31 - 1) == (None, 2**31 - 1)
    assert variable_value(integer, -(2**31)) == (None, -(2**31))
    assert "outside the Int32 range" in variable_value(integer, -(2**31) - 1)[0]
    assert variable_value(integer, 3.0) == (None, 3)  # a sweep's grid holds floats
    assert variable_value(integer, 3.5)[0] == "must be an integer, got 3.5"


def test_enumerations_take_item_names_or_values():
    level = var("input", "discrete", None, "Enumeration", items=(("Off", 1), ("On", 5)), declared_type="Level")
    assert variable_value(level, "On") == (None, 5) and variable_value(level, 1) == (None, 1)
    assert variable_value(level, 2)[0] == "= 2 is not the value of an item of Level (Off=1, On=5)"
    assert variable_value(level, "on")[0] == "'on' is not an item of Level (Off=1, On=5) (did you mean On?)"


def test_connections_join_equal_types_or_integer_to_real():
    real, integer, boolean = var(), var(type_="Integer"), var(type_="Boolean")
    assert connection_type_problem("a.y", integer, "b.u", real) is None
    assert connection_type_problem("a.y", real, "b.u", real) is None
    assert connection_type_problem("a.y", real, "b.u", integer) == (
        "a.y is Real and b.u is Integer; a connection joins variables of one type (or Integer -> Real)")
    assert connection_type_problem("a.y", boolean, "b.u", real) is not None
    one = var(type_="Enumeration", items=(("A", 1), ("B", 2)), declared_type="AB")
    other = var(type_="Enumeration", items=(("A", 1), ("C", 2)), declared_type="AC")
    assert connection_type_problem("a.y", one, "b.u", one) is None
    assert "whose items differ" in connection_type_problem("a.y", one, "b.u", other)
