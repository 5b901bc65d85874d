"""The loop solver on a pure-Python G (two gains in a loop, y1 = k1 y2 + c1, y2 = k2 y1): the
fixed point of x = G(x) is y1 = c1 / (1 - k1 k2); and the loops the connection graph finds."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from orchestrator.master.algebraic_loops import LoopNotConverged, LoopSolver
from orchestrator.model.graph import AlgebraicLoop, algebraic_loops
from orchestrator.model.scenario import Connection

LOOP = AlgebraicLoop(("a", "b"), (Connection("a", "y", "b", "u"), Connection("b", "y", "a", "u")))


class Gains(LoopSolver):
    def __init__(self, k1: float, c1: float, k2: float, max_iterations: int = 50):
        exchange = SimpleNamespace(array=np.zeros(2), index={"a.y": 0, "b.y": 1})
        super().__init__(LOOP, [], exchange, 1e-12, max_iterations)
        self.k1, self.c1, self.k2 = k1, c1, k2

    def evaluate(self, x):
        self.passes += 1
        self.exchange.array[:] = self.k1 * x[1] + self.c1, self.k2 * x[0]
        return self.exchange.array.copy()


@pytest.mark.parametrize(("k1", "newton"), [(0.001, False), (0.5, True), (2.0, True), (-3.0, True)])
def test_fixed_point_where_it_contracts_newton_where_it_does_not(k1, newton):
    solver = Gains(k1, 1.0, -0.8)
    solver.solve("in a test")
    y1 = 1.0 / (1 - k1 * -0.8)
    np.testing.assert_allclose(solver.exchange.array, [y1, -0.8 * y1], rtol=0, atol=1e-11)
    assert (solver.newton_iterations > 0) == newton
    assert solver.passes <= 20


def test_no_solution_is_refused_with_iterations_and_residual():
    solver = Gains(1.0, 1.0, 1.0, max_iterations=9)  # y1 = y1 + 1
    solver.time = 0.25
    with pytest.raises(LoopNotConverged, match=r"algebraic loop a \+ b \(a\.y -> b\.u, b\.y -> a\.u\) did not "
                                               r"converge in a test: \d+ iterations, residual \S+ > loop_tolerance"):
        solver.solve("in a test")


def model(feedthrough: dict) -> SimpleNamespace:
    return SimpleNamespace(model=SimpleNamespace(feedthrough=feedthrough))


def test_loops_are_the_strongly_connected_feedthrough_sets():
    through, stateful = model({"y": frozenset({"u"})}), model({"y": frozenset()})
    components = {"a": through, "b": through, "c": stateful, "d": through, "e": through}
    connections = [Connection(*c.replace("->", ".").split(".")) for c in
                   ("a.y->b.u", "b.y->a.u", "b.y->c.u", "c.y->d.u", "d.y->e.u", "e.y->d.u", "c.y->a.u")]
    loops = algebraic_loops(components, connections)
    assert sorted((loop.members, [str(c) for c in loop.connections]) for loop in loops) == [
        (("a", "b"), ["a.y -> b.u", "b.y -> a.u"]), (("d", "e"), ["d.y -> e.u", "e.y -> d.u"])]
    assert algebraic_loops({"a": through, "c": stateful},
                           [Connection("a", "y", "c", "u"), Connection("c", "y", "a", "u")]) == []
