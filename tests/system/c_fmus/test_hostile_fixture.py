"""The Hostile C FMU (tests/fixtures/c_fmus/Hostile) does what it is told: each misbehaviour is
checked under fmpy.simulate_fmu in a child Python process (`python -c`), by its exit status, what
it printed and what the FMU logged. Harmless with its defaults."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import pytest

# the child: simulate Hostile with the start values given, printing each finished step's time and
# each message the FMU logs as "log <status> <text>", then "done"
CHILD = textwrap.dedent("""
    import os, resource, sys
    import fmpy
    fmu, start, limit_mb = sys.argv[1], eval(sys.argv[2]), int(sys.argv[3])
    def logger(env, name, status, category, message):
        print("log", status, message.decode(), flush=True)
    def step_finished(t, recorder):
        print("step", t, flush=True)
        return True
    if limit_mb:  # room for limit_mb MiB more address space than now
        with open("/proc/self/status") as f:
            vm = next(int(line.split()[1]) for line in f if line.startswith("VmSize:")) * 1024
        resource.setrlimit(resource.RLIMIT_AS, (vm + (limit_mb << 20), resource.RLIM_INFINITY))
    try:
        result = fmpy.simulate_fmu(fmu, start_values=start, logger=logger, step_finished=step_finished)
    except Exception as exc:
        print("raised", type(exc).__name__, exc, flush=True)
        sys.exit(3)
    print("cwd", os.getcwd())
    print("maxrss_kb", resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
    print("rows", len(result), "y", result["y"][-1], "z", result["z"][-1])
    print("done", flush=True)
""")


def simulate(fmu, start: dict, timeout: float = 60, limit_mb: int = 0, env: dict | None = None,
             cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", CHILD, str(fmu), repr(start), str(limit_mb)], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})}, cwd=cwd)


def steps(out: str) -> list[float]:
    return [float(line.split()[1]) for line in out.splitlines() if line.startswith("step ")]


def logged(out: str) -> list[tuple[int, str]]:
    return [(int(line.split()[1]), line.split(" ", 2)[2]) for line in out.splitlines() if line.startswith("log ")]


@pytest.fixture(scope="module")
def hostile(c_fmus):
    return c_fmus["Hostile"]


def test_with_its_defaults_it_is_harmless_y_is_t_and_z_is_u(hostile):
    done = simulate(hostile, {"u": 2.5})
    assert done.returncode == 0, done.stderr
    assert "rows 11 y 1.0 z 2.5" in done.stdout and done.stdout.rstrip().endswith("done")
    assert logged(done.stdout) == []


@pytest.mark.parametrize("parameter, status", [("crash_at", -signal.SIGSEGV), ("abort_at", -signal.SIGABRT)])
def test_it_dies_of_a_signal_in_the_step_from_the_time_given(hostile, parameter, status):
    done = simulate(hostile, {parameter: 0.5})
    assert done.returncode == status, done.stderr
    assert steps(done.stdout) == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5])  # the step from 0.5 never ends
    assert "done" not in done.stdout


def test_exit_at_ends_the_process_with_status_0_in_the_step(hostile):
    done = simulate(hostile, {"exit_at": 0.3})
    assert done.returncode == 0, done.stderr
    assert steps(done.stdout) == pytest.approx([0.1, 0.2, 0.3]) and "done" not in done.stdout


@pytest.mark.slow
def test_hang_at_loops_for_ever_in_the_step(hostile):
    with pytest.raises(subprocess.TimeoutExpired) as hung:
        simulate(hostile, {"hang_at": 0.2}, timeout=5)
    out = hung.value.stdout or b""
    out = out.decode() if isinstance(out, bytes) else out
    assert steps(out) == pytest.approx([0.1, 0.2])


@pytest.mark.slow
def test_hang_at_ignores_sigint_but_not_sigkill(hostile):
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(hostile), repr({"hang_at": 0.0}), "0"],
                             stdout=subprocess.PIPE, text=True)
    try:
        with pytest.raises(subprocess.TimeoutExpired):  # Python's handler never runs inside the C call
            child.communicate(timeout=3)
        child.send_signal(signal.SIGINT)
        with pytest.raises(subprocess.TimeoutExpired):
            child.wait(timeout=1)
    finally:
        child.kill()
        child.communicate()
    assert child.returncode == -signal.SIGKILL


@pytest.mark.parametrize("where", ["terminate", "free"])
def test_crash_in_dies_after_every_step_in_terminate_or_free_instance(hostile, where):
    done = simulate(hostile, {"crash_in": where})
    assert done.returncode == -signal.SIGSEGV, done.stderr
    assert steps(done.stdout) == pytest.approx([0.1 * k for k in range(1, 11)]) and "done" not in done.stdout


def test_chdir_to_moves_the_process_in_the_first_step(hostile, tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    done = simulate(hostile, {"chdir_to": str(target)}, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert f"cwd {target}" in done.stdout


def test_allocate_mb_keeps_that_much_memory(hostile):
    done = simulate(hostile, {"allocate_mb": 64})
    assert done.returncode == 0, done.stderr
    maxrss_kb = next(int(line.split()[1]) for line in done.stdout.splitlines() if line.startswith("maxrss_kb"))
    assert maxrss_kb > 64 * 1024


def test_allocate_mb_that_cannot_be_had_is_an_error_with_its_reason(hostile):
    done = simulate(hostile, {"allocate_mb": 1024}, limit_mb=256)
    assert done.returncode == 3, done.stderr
    assert "raised FMICallException" in done.stdout
    assert (3, "fmi2DoStep: allocate_mb: malloc of 1024 MiB failed") in logged(done.stdout)


def test_log_flood_logs_that_many_warnings_per_step_and_the_steps_are_ok(hostile):
    done = simulate(hostile, {"log_flood": 7})
    assert done.returncode == 0, done.stderr
    warnings = logged(done.stdout)
    assert len(warnings) == 70 and {status for status, _ in warnings} == {1}  # fmi2Warning, loggingOn false
    assert warnings[0][1] == "fmi2DoStep: log_flood warning 1 of 7 in the step from t = 0 to 0.10000000000000001"
    assert "rows 11" in done.stdout


def test_hostile_instantiate_fails_gives_the_fmus_own_reason(hostile):
    reason = "license server lic.example.com:27000 is not reachable (100%)"
    done = simulate(hostile, {}, env={"HOSTILE_INSTANTIATE_FAILS": reason})
    assert done.returncode == 3, done.stderr
    assert logged(done.stdout) == [(3, reason)]
    assert "raised" in done.stdout and "step" not in done.stdout
