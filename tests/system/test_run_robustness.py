"""`orchestrator run` with an FMU that misbehaves (the Hostile C FMU, tests/fixtures/c_fmus/Hostile):
Ctrl-C and SIGTERM end a run within a second even while the FMU loops inside fmi2DoStep, a
time limit ends it the same way, and an FMU that crashes while it is freed, calls exit(0) or
changes the working directory costs neither the rows nor the place they are written to. Each
case in a process of its own (`python -m orchestrator.cli`, as the installed script runs), with
one `error:` line and no traceback.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.fixtures.paths import ROOT

PROMISE = 1.0  # s: a run ends this soon after a stop signal
BOUND = 3.0  # s: what the tests allow for it, on a machine shared with other work


@pytest.fixture(scope="module")
def hostile() -> Path:
    if shutil.which("gcc") is None or not sys.platform.startswith("linux"):
        pytest.skip("the C conformance FMUs need gcc and are built for linux64 only")
    from tests.fixtures.c_fmus.build import build_c_fmu

    return build_c_fmu("Hostile", ROOT / "build" / "c_fmus")


def scenario(folder: Path, fmu: Path, parameters: str = "", experiment: str = "", record: str = "") -> Path:
    """A scenario of Hostile alone as `plant` with `parameters`, 10 steps of 0.1 s and `experiment`
    (or `long`: 10^8 steps of 1 ms, a row a second)."""
    path = folder / "hostile.toml"
    values = ", ".join(["u = 0.0", *([parameters] if parameters else [])])
    path.write_text(f'[components.plant]\nfmu = "{fmu.as_posix()}"\nparameters = {{ {values} }}\n'
                    f"[experiment]\n{experiment or 'stop = 1.0'}\n{'' if experiment else 'step = 0.1'}\n{record}\n")
    return path


LONG = "stop = 1e5\nstep = 1e-3", "[record]\ninterval = 1.0"


def command(*args) -> list[str]:
    return [sys.executable, "-m", "orchestrator.cli", "run", *map(str, args)]


def run(*args, cwd=None, env=None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(command(*args), capture_output=True, text=True, cwd=cwd, timeout=timeout,
                          env={**os.environ, **(env or {})})


def errors(stderr: str) -> list[str]:
    assert "Traceback" not in stderr, stderr
    return [line for line in stderr.splitlines() if line.startswith("error:")]


def table(out: Path) -> list[list[str]]:
    with (out / "result.csv").open(newline="") as source:
        return list(csv.reader(source))[1:]


def metadata(out: Path) -> dict:
    return json.loads((out / "result.json").read_text())


def started(*args) -> subprocess.Popen:
    """A run whose time loop has started (it says so on stderr) and is inside the hanging step."""
    proc = subprocess.Popen(command(*args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stderr.readline()
    assert line.startswith("running "), line + proc.stderr.read()
    time.sleep(0.3)  # the three steps before the hanging one take microseconds
    assert proc.poll() is None, proc.communicate()
    return proc


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_ends_a_run_stuck_in_fmi2DoStep_within_a_second(hostile, tmp_path, signum):
    out = tmp_path / "out"
    proc = started(scenario(tmp_path, hostile, "hang_at = 0.3"), "--out", out)
    sent = time.monotonic()
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=30)
    took = time.monotonic() - sent
    assert took < BOUND, f"{took:.2f} s after the signal (promise: {PROMISE} s)"
    assert proc.returncode == 1, err
    assert errors(err) == [f"error: plant is stuck in fmi2DoStep at t = 0.3 s and cannot be interrupted in-process; "
                           f"wrote the 4 rows computed to {out / 'result.csv'}"]
    assert [float(row[0]) for row in table(out)] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    outcome = metadata(out)["outcome"]
    assert outcome["status"] == "interrupted" and outcome["time"] == pytest.approx(0.3)
    assert metadata(out)["rows"] == 4


def test_a_second_signal_ends_the_run_at_once(hostile, tmp_path):
    proc = started(scenario(tmp_path, hostile, "hang_at = 0.3"), "--out", tmp_path / "out")
    proc.send_signal(signal.SIGINT)
    time.sleep(0.05)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < BOUND and proc.returncode == 1
    assert errors(err) == ["error: interrupted again: aborting now"]


def test_sigterm_ends_a_long_run_between_steps_with_its_rows(hostile, tmp_path):
    out = tmp_path / "out"
    path = scenario(tmp_path, hostile, "", *LONG)
    proc = subprocess.Popen(command(path, "--out", out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr.readline().startswith("running ")
    time.sleep(0.5)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < BOUND and proc.returncode == 1, err
    (line,) = errors(err)
    assert line.startswith("error: run interrupted at t = ")
    rows = table(out)
    assert 1 <= len(rows) < 100_001 and metadata(out)["rows"] == len(rows)
    assert metadata(out)["outcome"]["status"] == "interrupted"


def test_timeout_ends_a_run_stuck_in_a_call_with_its_rows(hostile, tmp_path):
    out = tmp_path / "out"
    begun = time.monotonic()
    done = run(scenario(tmp_path, hostile, "hang_at = 0.5"), "--out", out, "--timeout", "1")
    assert time.monotonic() - begun < 1 + BOUND + 5  # start-up, the limit, the grace
    assert done.returncode == 124, done.stderr
    assert errors(done.stderr) == ["error: the run reached --timeout 1 s and plant is stuck in fmi2DoStep at t = 0.5 s "
                                   "(it cannot be interrupted in-process); wrote the 6 rows computed to "
                                   f"{out / 'result.csv'}"]
    assert len(table(out)) == 6
    assert metadata(out)["outcome"] == {"status": "stopped", "message": errors(done.stderr)[0][7:].split(";")[0],
                                        "time": pytest.approx(0.5), "instance": "plant", "reason": "timeout"}


def test_timeout_ends_a_long_run_between_steps(hostile, tmp_path):
    out = tmp_path / "out"
    path = scenario(tmp_path, hostile, "", *LONG)
    done = run(path, "--out", out, "--timeout", "1")
    assert done.returncode == 124, done.stderr
    (line,) = errors(done.stderr)
    assert line.startswith("error: the run reached --timeout 1 s at t = ")
    assert f"wrote {out / 'result.csv'} (" in done.stdout and metadata(out)["rows"] == len(table(out)) >= 2
    assert metadata(out)["outcome"]["reason"] == "timeout"


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0"])
def test_a_timeout_that_is_no_time_is_one_line(hostile, tmp_path, value):
    done = run(scenario(tmp_path, hostile), "--out", tmp_path / "out", f"--timeout={value}")
    assert done.returncode == 2
    assert errors(done.stderr) == [f"error: --timeout {float(value)}: must be a finite number of seconds > 0"]


def test_call_timeout_ends_a_run_stuck_in_a_call(hostile, tmp_path):
    import dataclasses

    from orchestrator.model.scenario import Experiment

    if "call_timeout" not in {f.name for f in dataclasses.fields(Experiment)}:
        pytest.skip("no [experiment] call_timeout yet")
    out = tmp_path / "out"
    done = run(scenario(tmp_path, hostile, "hang_at = 0.2", "stop = 1.0\nstep = 0.1\ncall_timeout = 0.5"), "--out",
               out)
    assert done.returncode == 124, done.stderr
    assert errors(done.stderr) == ["error: plant has been in fmi2DoStep at t = 0.2 s for more than call_timeout = "
                                   f"0.5 s; wrote the 3 rows computed to {out / 'result.csv'}"]
    assert metadata(out)["outcome"]["reason"] == "call-timeout"


@pytest.mark.parametrize("where", ["free", "terminate"])
def test_a_crash_while_the_instance_is_freed_keeps_every_row(hostile, tmp_path, where):
    out = tmp_path / "out"
    done = run(scenario(tmp_path, hostile, f'crash_in = "{where}"'), "--out", out)
    assert done.returncode == -signal.SIGSEGV, done.stderr  # the FMU's crash ends the process (no isolation)
    assert len(table(out)) == 11 and metadata(out)["outcome"] == {"status": "completed"}
    assert metadata(out)["rows"] == 11


def test_exit_inside_a_step_is_a_failure_with_the_rows(hostile, tmp_path):
    out = tmp_path / "out"
    done = run(scenario(tmp_path, hostile, "exit_at = 0.3"), "--out", out)
    assert done.returncode == 1, done.stderr
    assert errors(done.stderr) == ["error: plant called exit(0) in fmi2DoStep at t = 0.3 s; wrote the 4 rows computed "
                                   f"to {out / 'result.csv'}"]
    assert len(table(out)) == 4
    assert metadata(out)["outcome"]["reason"] == "exit" and metadata(out)["outcome"]["instance"] == "plant"


def test_a_chdir_inside_a_step_changes_nothing(hostile, tmp_path):
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir()
    elsewhere.mkdir()
    done = run(scenario(tmp_path, hostile, f'chdir_to = "{elsewhere.as_posix()}"'), "--out", "out", "--plot",
               cwd=work)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (work / "out").iterdir()) == ["result.csv", "result.json", "result.png"]
    assert list(elsewhere.iterdir()) == []
    assert len(table(work / "out")) == 11


def test_a_stop_signal_ends_a_run_that_livelocks_in_its_own_code(built_fmus, tmp_path):
    # a step stretched onto the record time exceeds min_step, is rejected and proposed again for
    # ever: no FMU is stuck, the master's loop does not look at the stop flag
    path = tmp_path / "livelock.toml"
    path.write_text(f'connections = ["source.y -> lag.u"]\n[components.source]\nfmu = "{built_fmus["Sine"]}"\n'
                    f'[components.lag]\nfmu = "{built_fmus["FirstOrder"]}"\nparameters = {{ T = 0.05 }}\n'
                    "[experiment]\nstop = 1.0\nstep = 1e-3\ntolerance = 1e-300\n")
    out = tmp_path / "out"
    proc = subprocess.Popen(command(path, "--out", out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stderr.readline().startswith("running ")
    time.sleep(1.0)
    sent = time.monotonic()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < BOUND and proc.returncode == 1, err
    (line,) = errors(err)
    assert line.startswith(("error: the run did not end within 0.75 s of the signal (busy in ",
                            "error: run interrupted"))
    assert metadata(out)["rows"] == len(table(out)) >= 1 and metadata(out)["outcome"]["status"] == "interrupted"
