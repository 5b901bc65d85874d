"""The step-size controller and the record grid together (master.step_control): a step that the
grid stretched onto a record time from min_step is accepted, so that an error that never falls
below the tolerance cannot reject the same step forever; any longer step is rejected."""

from __future__ import annotations

from orchestrator.master.step_control import STRETCH, RecordGrid, StepController

MIN_STEP = 1e-6


def test_a_step_stretched_from_min_step_onto_a_record_time_is_accepted():
    grid, controller = RecordGrid(0.0, 1.0, 0.01), StepController(2, MIN_STEP, 0.01)
    t = 0.01 - 1.03 * MIN_STEP  # the record time 0.01 is 1.03 min_step away
    h, end, on_grid = grid.clip(t, MIN_STEP, 1)
    assert on_grid and end == 0.01 and h > MIN_STEP
    assert controller.propose(float("inf"), h).accept


def test_the_loop_of_rejections_ends_for_any_error():
    """Each rejection shortens the step, down to min_step or its stretch: a bounded number of tries."""
    grid, controller = RecordGrid(0.0, 1.0, 0.01), StepController(2, MIN_STEP, 0.01)
    t, wanted = 0.0, 0.01
    for _ in range(100):
        h, _, _ = grid.clip(t, wanted, 1)
        decision = controller.propose(1e300, h)
        if decision.accept:
            break
        wanted = decision.h_next
    assert decision.accept and h <= MIN_STEP * STRETCH * (1 + 1e-12)


def test_a_longer_step_with_too_large_an_error_is_rejected():
    controller = StepController(2, MIN_STEP, 0.01)
    assert not controller.propose(2.0, MIN_STEP * STRETCH * 1.01).accept
    assert controller.propose(0.5, 1e-3).accept
