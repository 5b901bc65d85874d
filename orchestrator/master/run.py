"""`run(scenario)`: instantiate every FMU, initialize, loop, return the Result;
`run_prefix(scenario, steps)`: the same up to a branch time, returning its Snapshot."""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Mapping
from contextlib import ExitStack, suppress
from functools import partial

from ..errors import Interrupted, SimulationStopped, UserError
from ..fmi import Status, new_instance
from ..fmi.fmu_log import counted, summary
from ..fmi.protocol import Instance
from ..fmi.reuse import InstancePool
from ..memory_limits import refuse_short, table_bytes
from ..model.graph import algebraic_loops, stepping_order
from ..model.scenario import Experiment, Scenario
from ..results import EndedBy, Result
from ..signals import stop_signals_as_flag
from . import stops
from .algebraic_loops import LoopCallFailed, LoopNotConverged, LoopSolver, loop_solvers, with_loops
from .branch import AtBranch, Branch, PrefixDone, Snapshot, restore
from .breakpoints import Splitting, breakpoints_of
from .controlled import Steps, controlled_loop, replay_loop
from .drive import Drive, Driven, DriveWriters, checked
from .exchange import Exchange
from .extrapolation import Extrapolating, History, extrapolated
from .loop import time_loop
from .policies import POLICIES, Policy, Stage, function_of
from .recorder import Recorder
from .richardson import with_companion, with_fixed_step_estimate
from .step_control import RecordGrid, coupling_order

Replay = list[tuple[float, float, bool]]
OnResult = Callable[[Result], None]


def run(scenario: Scenario, progress=None, drives: Mapping[str, Drive] | None = None,
        pool: InstancePool | None = None, *, branch: Branch | None = None, estimate: bool = True,
        on_result: OnResult | None = None, watch=None) -> Result:
    """Run the scenario; a run that stops early (an FMU's failure, Ctrl-C in the loop) returns its
    rows so far with `stopped` set; one that an FMU ended (fmi2Terminated) ends normally, with its
    last row at that time and `ended_by` set. Raises FmiError if an FMU cannot be instantiated or
    initialized, Interrupted on Ctrl-C before the loop. `progress`, if given, has `start(n_steps)`
    and is called with the number of steps done every so often. `drives` sets free inputs from
    functions of time (see master.drive). With `pool`, the instances are taken from it and given
    back (restarted, not re-instantiated, by the next run of the same FMUs). With `branch`, values
    change at a step, and the run may continue from a snapshot (see master.branch and
    `run_prefix`; fixed steps only).

    The result carries an `error_estimate` per recorded Real variable (master.richardson): under
    step-size control always (its rows are those of the controlled run's steps in quarters), with
    fixed steps from a companion run at twice the step unless `estimate` is False (that run costs
    about half the run again).

    `on_result(result)`, if given, is called with the run's own result (before any companion
    run) while its instances are still alive, with the working directory as it was when the run
    started: rows written there survive an FMU that crashes while it is freed. `watch`, if given,
    is told how to build the rows so far (`watch.recording(build)`, build(stop) -> Result) for
    whoever must end a run that cannot end by itself (orchestrator.cli.run_guard)."""
    drives = checked(scenario, drives)
    result, steps = _run(scenario, progress, drives, pool, branch, on_result=on_result, watch=watch)
    order = order_of(scenario)
    if steps is not None:
        return with_companion(result, steps.sequence,
                              lambda sequence: _run(scenario, None, drives, pool, replay=sequence)[0], order)
    if estimate and branch is None:
        return with_fixed_step_estimate(result, scenario, lambda coarse: _run(coarse, None, drives, pool)[0], order)
    return result


def run_prefix(scenario: Scenario, steps: int, pool: InstancePool | None = None) -> Snapshot:
    """The run up to its branch time start + steps * step, as the Snapshot other runs continue
    from (`run(..., branch=Branch(steps, values, snapshot))`). Raises SimulationStopped if the
    run stops or an FMU ends it before then."""
    try:
        result, _ = _run(scenario, None, {}, pool, Branch(steps), prefix=True)
    except PrefixDone as done:
        return done.snapshot
    if result.stopped is not None:
        raise result.stopped
    end = result.ended_by.time if result.ended_by is not None else scenario.experiment.stop
    raise SimulationStopped(f"the run ended at t = {end:g} s, before the branch time "
                            f"t = {scenario.experiment.start + steps * scenario.experiment.step:g} s"
                            + (f" ({result.ended_by})" if result.ended_by is not None else ""),
                            time=end, status="ended", instance=result.ended_by.instance if result.ended_by else None)


def order_of(scenario: Scenario) -> int:
    """The global order p of the scenario's coupling (step_control.coupling_order)."""
    fed = {c.target for c in scenario.connections}
    return coupling_order(scenario.experiment.extrapolation,
                          [scenario.components[name].model.can_interpolate_inputs for name in fed])


def _run(scenario: Scenario, progress, drives: dict, pool: InstancePool | None = None, branch: Branch | None = None,
         replay: Replay | None = None, prefix: bool = False, on_result: OnResult | None = None,
         watch=None) -> tuple[Result, Steps | None]:
    """The run (or, given `replay`, the steps (t, h, on_grid) taken as they are) and its Steps;
    a `prefix` run raises PrefixDone with its Snapshot at the branch time."""
    exp = scenario.experiment
    cwd = _working_directory()
    with stop_signals_as_flag() as interrupted, ExitStack() as cleanup:
        cleanup.callback(_back_to, cwd)  # last: after an FMU's chdir(), or fmpy's after a library failed to load
        instances = _set_up(cleanup, pool, scenario, interrupted)
        exchange = Exchange(instances, scenario.connections, scenario.recorded_variables(),
                            rate_order=int(exp.extrapolation))
        stages = [Stage(inst, exchange.feeds[name], inst.stepper(), exchange.readers.get(name))
                  for name, inst in instances.items()]
        writers = DriveWriters(instances, drives)
        if (failure := writers.write(exp.start, 0.0)) is not None:
            raise failure.instance.failure(failure.function, failure.status, exp.start)
        solvers = loop_solvers(algebraic_loops(scenario.components, scenario.connections), stages, exchange, exp)
        for solver in solvers:
            cleanup.callback(solver.free_states)
        _initialize(stages, solvers, exp.start, {n for n, c in scenario.components.items() if c.time_known})
        _stop_if(interrupted, "during initialization")
        splits = breakpoints_of(scenario)
        policy, history = _policy(exp, with_loops(stages, solvers), stages, solvers, exchange, bool(splits))
        if drives:
            policy = Driven(policy, writers)
        if splits:
            policy = Splitting(policy, splits)
        recorder, row_step, stopped, steps = _march(scenario, policy, history, exchange, instances, solvers,
                                                    interrupted, progress, replay, branch, prefix, watch)
        result = _result(recorder, exchange, exp, row_step, stopped, steps, solvers, instances)
        recorder.release()
        if watch is not None:
            watch.recording(partial(_ended, result))  # the rows are the result's now
        if on_result is not None:
            _back_to(cwd)
            on_result(result)
        return result, steps


def _set_up(cleanup: ExitStack, pool: InstancePool | None, scenario: Scenario,
            interrupted: list) -> dict[str, Instance]:
    """Every instance, in stepping order, opened and its parameters set."""
    algorithm = POLICIES[scenario.experiment.algorithm]
    names = list(scenario.components)
    order = stepping_order(names, scenario.connections) if algorithm.in_dependency_order else names
    # a time-known signal is stepped after what it feeds: they integrate from its value at t
    order = [n for n in order if not scenario.components[n].time_known] + \
        [n for n in order if scenario.components[n].time_known]
    instances = {}
    for name in order:
        component = scenario.components[name]
        instances[name] = instance = _instance(cleanup, pool, name, component.model, scenario.experiment)
        _stop_if(interrupted, f"while setting up {name}")
        instance.set_values(component.parameters)
        _stop_if(interrupted, f"while setting up {name}")
    return instances


def _result(recorder: Recorder, exchange: Exchange, exp: Experiment, row_step: float, stopped, steps: Steps | None,
            solvers: list[LoopSolver], instances: dict[str, Instance]) -> Result:
    """The Result of a run: its rows, how it ended, its steps, and what its FMUs logged (if anything)."""
    ended_by = stopped if isinstance(stopped, EndedBy) else None
    stop = stopped if isinstance(stopped, SimulationStopped) else None
    taken = steps.as_dict() if steps is not None else _fixed_steps(exp, ended_by or stop)
    result = recorder.result(exchange, exp.start, row_step, stopped=stop, ended_by=ended_by, steps=taken,
                             loop_iterations={str(solver.loop): solver.total_passes for solver in solvers})
    logs = {name: log for name, instance in instances.items() if (log := summary(instance)) is not None}
    return dataclasses.replace(result, fmu_log=logs) if logs else result


def _working_directory() -> str | None:
    try:
        return os.getcwd()
    except OSError:  # gone already (fmpy left an earlier run in a deleted folder)
        return None


def _back_to(cwd: str | None) -> None:
    if cwd is not None:
        with suppress(OSError):
            os.chdir(cwd)


def _fixed_steps(exp: Experiment, end_by: EndedBy | SimulationStopped | None) -> dict:
    """What a fixed-step run did: the steps up to its end (stop, stop or FMU's end), all of one length."""
    end = None if end_by is None else end_by.time
    taken = exp.n_steps if end is None else math.floor((end - exp.start) / exp.step + 1e-9)
    return {"accepted": taken, "rejected": 0, "smallest": exp.step, "largest": exp.step}


def _instance(cleanup: ExitStack, pool: InstancePool | None, name: str, model, exp) -> Instance:
    """An instance set up for the experiment, released (or given back to `pool`) by `cleanup`."""
    if pool is None:
        instance = new_instance(name, model)
        counted(instance)  # what it logs is counted, for a run that succeeds (fmi.fmu_log)
        cleanup.callback(instance.close)
        instance.open(exp.start, exp.stop)
        return instance
    instance = pool.acquire(name, model, exp.start, exp.stop)
    cleanup.callback(pool.release, instance)
    counted(instance)
    return instance


def _stop_if(interrupted: list, when: str) -> None:
    if interrupted:
        raise Interrupted(f"run interrupted {when}; nothing was computed")


def _march(scenario: Scenario, policy: Policy, history: History | None, exchange: Exchange,
           instances: dict[str, Instance], solvers: list[LoopSolver], interrupted: list, progress,
           replay: Replay | None, branch: Branch | None, prefix: bool, watch=None):
    """The time loop, fixed, controlled or replayed: (recorder, time between rows (of `every`
    steps when fixed), the stop (SimulationStopped, EndedBy or None), the controller's Steps or None)."""
    exp = scenario.experiment
    if exp.tolerance is None:
        recorder, row_step, steps, march = _fixed(scenario, policy, history, exchange, instances, interrupted,
                                                  progress, branch, prefix)
    else:
        if branch is not None:
            raise ValueError("a run can branch only with fixed steps (no tolerance)")
        assert history is not None  # a controlled run keeps one (its rollbacks restore it)
        row_step = scenario.record_interval or exp.step
        grid = RecordGrid(exp.start, exp.stop, row_step)
        recorder, steps = _recorder(exchange, grid.count, 1), Steps()
        if progress is not None:
            progress.start(grid.count)  # counted in record rows: the number of steps is not known before

        def march():
            if replay is not None:
                return replay_loop(policy, exchange, recorder, grid, replay, interrupted)
            return controlled_loop(policy, exchange, recorder, exp, row_step, list(instances.values()), history,
                                   order_of(scenario), interrupted, steps, progress)
    if watch is not None:
        watch.recording(partial(_rows_so_far, recorder, exchange, exp.start, row_step))
    try:
        stopped = march()
    except LoopNotConverged as stop:
        stopped = stops.loop_not_converged(stop)
    except LoopCallFailed as failed:
        stopped = stops.failed(failed.failure, *_step_of(solvers))
    except MemoryError:  # the rows so far are kept, as for any other stop
        t = exp.start + max(0, recorder.rows - 1) * recorder.every * row_step
        stopped = SimulationStopped(f"run stopped at t = {t:g} s: out of memory", time=t, status="out-of-memory")
    return recorder, row_step, stopped, steps


def _fixed(scenario: Scenario, policy: Policy, history: History | None, exchange: Exchange,
           instances: dict[str, Instance], interrupted: list, progress, branch: Branch | None, prefix: bool):
    """The fixed-step loop's (recorder, time between rows, None, march)."""
    exp = scenario.experiment
    every = round(scenario.record_interval / exp.step) if scenario.record_interval else 1
    recorder = _recorder(exchange, exp.n_steps, every)
    done = 0
    if branch is not None:
        if branch.snapshot is not None:
            restore(branch.snapshot, instances, exchange, recorder, history)
            done = branch.snapshot.steps
        policy = AtBranch(policy, branch, instances, exchange, recorder, done, history, prefix)
    if progress is not None:
        progress.start(exp.n_steps)

    def march():
        return time_loop(policy, exchange, recorder, exp.start, exp.step, exp.n_steps, interrupted, progress, done)
    return recorder, exp.step, None, march


def _recorder(exchange: Exchange, n_steps: int, every: int) -> Recorder:
    """The run's Recorder, refused in one line where its rows and their named copy would not fit."""
    rows, width = n_steps // every + 2, len(exchange.array)
    refuse_short(table_bytes(rows, width), f"the recorded table ({rows:.3g} rows of {width} values)")
    try:
        return Recorder(exchange, n_steps, every)
    except MemoryError:
        raise UserError(f"the recorded table ({n_steps // every + 2:.3g} rows of {len(exchange.array)} values) cannot "
                        "be allocated: out of memory; record fewer variables ([record] variables) or fewer rows "
                        "(a longer [record] interval)") from None


def _ended(result: Result, stop: SimulationStopped) -> Result:
    return dataclasses.replace(result, stopped=stop)


def _rows_so_far(recorder: Recorder, exchange: Exchange, t0: float, row_step: float, stop: SimulationStopped) -> Result:
    """The rows recorded until now, as the Result of a run that `stop` ended (run_guard)."""
    return recorder.result(exchange, t0, row_step, stopped=stop, ended_by=None, steps={}, loop_iterations={})


def _policy(exp: Experiment, stepped: list[Stage], stages: list[Stage], solvers: list[LoopSolver],
            exchange: Exchange, split: bool = False) -> tuple[Policy, History | None]:
    """The stepping policy over `stepped` (loops as one stage each) and the history of exchanged
    values (None on the plain path); with extrapolation, its feeds extrapolated and a policy that
    keeps the history (order 0 without step control is the plain, fastest path). `split`: steps
    are cut at breakpoints, so even a fixed-step run's samples are not evenly spaced."""
    algorithm = POLICIES[exp.algorithm]
    if not exp.extrapolation:
        history = History(exchange.array, 0) if exp.tolerance is not None else None
        return algorithm(stepped, may_roll_back=exp.tolerance is not None), history
    position = {stage.instance.name: k for k, stage in enumerate(stages)}
    for solver in solvers:  # members are stepped together, where the first one stands
        first = position[solver.stages[0].instance.name]
        position.update(dict.fromkeys((stage.instance.name for stage in solver.stages), first))
    order = int(exp.extrapolation)
    history = History(exchange.array, order, fixed=exp.tolerance is None and not split, rates=exchange.rates,
                      all_rated=exchange.all_rated)
    stepped = extrapolated(stepped, exchange, history, position if algorithm.in_dependency_order else None)
    instances = [stage.instance for stage in stages]
    corrected = instances if order == 2 and all(i.model.can_get_set_state for i in instances) else None
    policy = algorithm(stepped, may_roll_back=exp.tolerance is not None or corrected is not None)
    return Extrapolating(policy, history, corrected), history


def _step_of(solvers: list[LoopSolver]) -> tuple[float, float]:
    """(t, h) of the step a loop was iterating when one of its calls failed."""
    return next(solver.stepping for solver in solvers if solver.stepping is not None)


def _initialize(stages: list[Stage], solvers: list[LoopSolver], start: float, time_known: set[str]) -> None:
    """Initialization mode: propagate values through feedthrough chains (one pass per instance
    suffices; each pass solves the algebraic loops afresh), then leave it. Time-known signals,
    stepped last, are read first: what they feed gets their values at the start, not zeros."""
    for stage in stages:
        stage.instance.enter_initialization_mode()
    for stage in stages:
        if stage.instance.name in time_known and stage.read is not None and (status := stage.read()) > Status.WARNING:
            raise stage.instance.failure(function_of(stage.read, stage.instance.getter_name("Real")), status, start)
    for _ in stages:
        for stage in stages:
            for function, call in ((stage.instance.setter_name("Real"), stage.feed),
                                   (stage.instance.getter_name("Real"), stage.read)):
                if call is not None and (status := call()) > Status.WARNING:
                    raise stage.instance.failure(function_of(call, function), status, start)
        for solver in solvers:
            try:
                solver.initialize(start)
            except LoopCallFailed as failed:
                raise failed.failure.instance.failure(failed.failure.function, failed.failure.status, start) from None
    for stage in stages:
        stage.instance.exit_initialization_mode()
    for stage in stages:
        if stage.read is not None and (status := stage.read()) > Status.WARNING:
            raise stage.instance.failure(function_of(stage.read, stage.instance.getter_name("Real")), status, start)
