"""The FMUs through fmpy's low-level API against the paper, closed forms and scipy."""

from __future__ import annotations

import csv
import math
import re
import subprocess
import sys
from collections import deque
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

from antiresonance.blocks.chain_dynamics import ChainParameters, LinkChain, Rk4Integrator
from antiresonance.blocks.rio_dynamics import RioParameters, rio_output, rio_rhs
from orchestrator.fmi import free_slave
from orchestrator.fmi.log_routing import logging_callbacks, release_logging_callbacks

BIN = Path(sys.executable).parent
BLOCKS = ("Sine", "FirstOrder", "Rio", "Swimmer", "Swimmer4", "Swimmer5")


class Slave:
    """One FMU instance driven through fmpy's FMU2Slave; FMI messages are kept in `messages`."""

    def __init__(self, fmu: Path, unzipped: Path, instance: str = "block"):
        md = read_model_description(str(fmu))
        self.variables = {v.name: v for v in md.modelVariables}
        # fmpy's C log proxy keeps one process-wide logger: a per-instance Python callback would
        # dangle once this object is gone, so use the process-lived one of the FMI layer
        self._log: deque[tuple[int, str]] = deque()
        self._callbacks = logging_callbacks(self._log)
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzipped),
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance)
        self.fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.fatal = False

    @property
    def messages(self) -> list[str]:
        """What the FMU logged at Warning or worse."""
        return [text for _, text in self._log]

    def initialize(self, start_time: float = 0.0, **parameters) -> None:
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for name, value in parameters.items():
            self.set(name, value)
        try:
            self.fmu.exitInitializationMode()
        except FMICallException:
            self.fatal = True
            raise

    def set(self, name: str, value) -> None:
        v = self.variables[name]
        if v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            self.fmu.setReal([v.valueReference], [float(value)])

    def get(self, *names: str) -> list[float]:
        return self.fmu.getReal([self.variables[n].valueReference for n in names])

    def outputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def close(self) -> None:
        if not self.fatal:  # after fmi2Fatal only fmi2FreeInstance is allowed
            self.fmu.terminate()
        free_slave(self.fmu)
        release_logging_callbacks(self._callbacks)


@pytest.fixture(scope="module")
def unzipped(built_fmus, tmp_path_factory):
    root = tmp_path_factory.mktemp("unzipped")
    return {name: Path(extract(str(path), unzipdir=str(root / name))) for name, path in built_fmus.items()}


@pytest.fixture
def open_slave(built_fmus, unzipped):
    opened = []

    @contextmanager
    def _open(name: str, instance: str = "block"):
        slave = Slave(built_fmus[name], unzipped[name], instance)
        opened.append(slave)
        yield slave

    yield _open
    for slave in opened:
        slave.close()


# ---- Fig. 2: Sine (30 uN*m, 2 Hz) -> Swimmer, 1 ms, 10 s ----------------------------------------
H, STOP, DRIVE_HZ, A_DRIVE = 1e-3, 10.0, 2.0, 3e-5


def fundamental(signal: np.ndarray, t: np.ndarray, hz: float) -> complex:
    """Phasor of the hz component, by projection over whole periods (the caller picks them)."""
    return 2 * np.mean(signal * np.exp(-2j * np.pi * hz * t))


@pytest.fixture(scope="module")
def fig2_run(built_fmus, unzipped):
    source, plant = Slave(built_fmus["Sine"], unzipped["Sine"], "source"), \
        Slave(built_fmus["Swimmer"], unzipped["Swimmer"], "plant")
    try:
        source.initialize()  # defaults: amplitude 30 uN*m, f 2 Hz
        plant.initialize()
        y_ref, u_ref = [source.variables["y"].valueReference], [plant.variables["u"].valueReference]
        out_refs = [plant.variables[n].valueReference for n in ("phi1", "phi2", "vx")]
        n = round(STOP / H)
        rows = np.empty((n + 1, 3))
        rows[0] = plant.fmu.getReal(out_refs)
        for k in range(n):
            t = k * H
            plant.fmu.setReal(u_ref, source.fmu.getReal(y_ref))
            source.fmu.doStep(t, H)
            plant.fmu.doStep(t, H)
            rows[k + 1] = plant.fmu.getReal(out_refs)
    finally:
        source.close()
        plant.close()
    t = np.arange(n + 1) * H
    last = slice(round(5.0 / H), n)  # [5 s, 10 s): ten whole periods
    return t[last], rows[last]


def test_fig2_mean_speed_amplitudes_and_phase_lag(fig2_run):
    t, rows = fig2_run
    assert rows[:, 2].mean() == pytest.approx(-0.065, rel=0.05)  # paper: about -0.065 m/s
    phi1, phi2 = (fundamental(rows[:, i], t, DRIVE_HZ) for i in (0, 1))
    assert math.degrees(abs(phi1)) == pytest.approx(80, abs=4)
    assert math.degrees(abs(phi2)) == pytest.approx(50, abs=4)
    assert math.degrees(np.angle(phi1 * np.conj(phi2))) == pytest.approx(90, abs=6)  # phi2 lags phi1


def test_fig2_fmu_run_agrees_with_solve_ivp_of_the_plain_model(fig2_run):
    t, rows = fig2_run
    chain = LinkChain()
    omega = 2 * np.pi * DRIVE_HZ
    sol = solve_ivp(lambda s, x: chain.rhs(x, A_DRIVE * math.sin(omega * s)), (0.0, STOP), chain.rest_state(),
                    method="DOP853", rtol=1e-8, atol=1e-12, t_eval=t)
    assert sol.success
    assert rows[:, 2].mean() == pytest.approx(sol.y[2 * chain.n].mean(), rel=0.005)


def test_swimmer_integrates_a_long_communication_step_accurately(open_slave):
    # constant torque: the held input is exact, so any step must follow the continuous solution
    chain, u, h = LinkChain(), 2e-5, 0.25
    with open_slave("Swimmer") as plant:
        plant.initialize()
        plant.set("u", u)
        got = []
        for k in range(8):
            plant.fmu.doStep(k * h, h)
            got.append(plant.get("phi1", "vx", "x"))
    t = h * np.arange(1, 9)
    sol = solve_ivp(lambda s, x: chain.rhs(x, u), (0.0, t[-1]), chain.rest_state(), method="DOP853",
                    rtol=1e-11, atol=1e-14, t_eval=t)
    expected = np.column_stack([sol.y[0] - sol.y[1], sol.y[2 * chain.n], sol.y[2 * chain.n + 2]])
    # RK4 substeps of 0.2 / the fastest rate (5 ms): ~1e-6 relative after 2 s; a held input done wrong is >1e-3
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-9)


# ---- n-link swimmers: the plain model's RK4, step for step ----------------------------------------
N_LINK_CASES = {  # block -> (links, FMU parameters, the ChainParameters they stand for)
    "Swimmer": (3, {"m2": 5e-4, "k": 3e-5}, ChainParameters(masses=(0.0013 / 3, 5e-4, 0.0013 / 3), stiffness=3e-5)),
    "Swimmer4": (4, {"m": 2e-3, "ell": 0.12, "d": 0.01}, ChainParameters(masses=(5e-4,) * 4, length=0.12, width=0.01)),
    "Swimmer5": (5, {"k": 1e-5, "water": False}, ChainParameters(masses=(2.6e-4,) * 5, stiffness=1e-5, water=False)),
}


@pytest.mark.parametrize("name", N_LINK_CASES)
def test_n_link_swimmer_equals_the_plain_model_rk4_at_the_same_step(open_slave, name):
    n, parameters, chain_parameters = N_LINK_CASES[name]
    chain = LinkChain(chain_parameters)
    integrator, h, f_drive = Rk4Integrator(chain), 2e-3, 3.0
    names = [*(f"phi{i}" for i in range(1, n)), "theta_o", "vx", "vy", "x", "y",
             *(f"theta{i}" for i in range(1, n + 1))]
    with open_slave(name) as plant:
        plant.initialize(**parameters)
        assert sorted(plant.outputs()) == sorted(names)
        state, rows, expected = chain.rest_state(), [], []
        for k in range(1500):  # 3 s
            u = 3e-5 * math.sin(2 * math.pi * f_drive * k * h)
            plant.set("u", u)
            plant.fmu.doStep(k * h, h)
            rows.append(plant.get(*names))
            state = integrator.advance(state, u, h)
            theta = state[:n]
            expected.append([*(chain.C @ theta), theta.mean(), *state[2 * n :], *theta])
    np.testing.assert_allclose(rows, expected, rtol=1e-12, atol=1e-15)
    assert np.ptp(np.array(rows)[:, 0]) > 0.1  # phi1 swings (rad)


# ---- FirstOrder: exact for a held input -------------------------------------------------------
STEP_SIZES = (1e-4, 1e-3, 0.01, 0.05, 0.2)


@pytest.mark.parametrize("h", STEP_SIZES)
def test_first_order_step_response_is_exact_at_any_step(open_slave, h):
    k, T, y0, u = 2.5, 0.05, 0.3, 1.5
    n = round(1.0 / h)
    with open_slave("FirstOrder") as lag:
        lag.initialize(k=k, T=T, y_start=y0)
        assert lag.get("y") == [y0]
        lag.set("u", u)
        got = []
        for j in range(n):
            lag.fmu.doStep(j * h, h)
            got.append(lag.get("y")[0])
    t = h * np.arange(1, n + 1)
    np.testing.assert_allclose(got, k * u + (y0 - k * u) * np.exp(-t / T), rtol=0, atol=1e-12)


@pytest.mark.parametrize("h", STEP_SIZES)
def test_first_order_sine_response_equals_the_zero_order_hold_closed_form(open_slave, h):
    # u_j = sin(w t_j) held on [t_j, t_j + h]; with a = exp(-h/T) and z = exp(j w h):
    # y_n = a^n y0 + k (1 - a) sum_{j<n} a^(n-1-j) sin(w h j) = a^n y0 + k (1 - a) Im((z^n - a^n)/(z - a))
    k, T, y0, w = math.sqrt(2), 1 / (7 * math.pi), -0.2, 2 * math.pi * 3.0
    n = round(2.0 / h)
    with open_slave("FirstOrder") as lag:
        lag.initialize(y_start=y0)  # the paper's k and T are the defaults
        got = []
        for j in range(n):
            lag.set("u", math.sin(w * j * h))
            lag.fmu.doStep(j * h, h)
            got.append(lag.get("y")[0])
    a, z, m = math.exp(-h / T), np.exp(1j * w * h), np.arange(1, n + 1)
    expected = a**m * y0 + k * (1 - a) * ((z**m - a**m) / (z - a)).imag
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


# ---- Sine --------------------------------------------------------------------------------------
def test_sine_equals_its_formula_on_the_grid(open_slave):
    amplitude, f, phase, offset, start, t0, h = 2.0, 3.0, 0.5, 0.1, 0.255, 1.0, 0.01
    with open_slave("Sine") as source:
        source.initialize(start_time=t0, amplitude=amplitude, f=f, phase=phase, offset=offset, startTime=t0 + start)
        got = [source.get("y")[0]]
        for j in range(100):
            source.fmu.doStep(t0 + j * h, h)
            got.append(source.get("y")[0])
    t = t0 + h * np.arange(101)
    expected = np.where(t < t0 + start, offset, offset + amplitude * np.sin(2 * np.pi * f * (t - t0 - start) + phase))
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    assert got[0] == offset and got[-1] != offset


def test_sine_defaults_are_the_fig2_drive(open_slave):
    with open_slave("Sine") as source:
        source.initialize()
        source.fmu.doStep(0.0, 0.125)  # a quarter period of 2 Hz: the crest
        assert source.get("y")[0] == pytest.approx(3e-5, rel=1e-12)


# ---- Rio ----------------------------------------------------------------------------------------
def test_rio_without_feedback_oscillates_as_its_own_ode(open_slave):
    params, h, stop = RioParameters(h=0.0), 0.01, 2.0
    with open_slave("Rio") as rio:
        rio.initialize(h=0.0)
        got = [rio.get("y")[0]]
        for k in range(round(stop / h)):
            rio.set("u", 0.7)  # ignored with h = 0
            rio.fmu.doStep(k * h, h)
            got.append(rio.get("y")[0])
    t = h * np.arange(len(got))
    sol = solve_ivp(lambda s, x: rio_rhs(x, 0.0, params), (0.0, stop), params.initial_state(), method="DOP853",
                    rtol=1e-11, atol=1e-13, t_eval=t)
    expected = [rio_output(x, params) for x in sol.y.T]
    np.testing.assert_allclose(got, expected, rtol=0, atol=2e-4 * params.g)  # RK4 at 1 ms: ~6e-5 g
    crossings = np.count_nonzero(np.diff(np.sign(got[len(got) // 2:])) != 0)
    assert crossings >= 4  # a sustained oscillation, not a decay to rest
    assert max(np.abs(got[len(got) // 2:])) > params.g  # of large amplitude (|y| <= 2 g)


# ---- state: get/set and serialize --------------------------------------------------------------
DRIVES = {  # non-default parameters (the state must carry them) and an input sequence
    "Sine": ({"f": 3.0, "phase": 0.3}, None),
    "FirstOrder": ({"k": 2.0, "T": 0.1}, [1.0, -0.5, 0.25, 2.0, 0.0]),
    "Rio": ({"f_o": 5.0, "h": 300.0}, [0.1, -0.2, 0.3, 0.0, 0.05]),
    "Swimmer": ({"m1": 6e-4, "water": True}, [3e-5, -2e-5, 1e-5, 0.0, 2.5e-5]),
    "Swimmer4": ({"m": 2e-3, "k": 3e-5}, [3e-5, -2e-5, 1e-5, 0.0, 2.5e-5]),
    "Swimmer5": ({"ell": 0.12, "water": False}, [3e-5, -2e-5, 1e-5, 0.0, 2.5e-5]),
}


@pytest.mark.parametrize("name", BLOCKS)
def test_rollback_and_serialized_state_give_bit_identical_outputs(open_slave, name):
    parameters, inputs = DRIVES[name]
    h = 0.013

    def run(slave, k0):
        rows = []
        for j, u in enumerate(inputs or [None] * 5):
            if u is not None:
                slave.set("u", u)
            slave.fmu.doStep((k0 + j) * h, h)
            rows.append(slave.get(*slave.outputs()))
        return rows

    with open_slave(name, "first") as slave, open_slave(name, "second") as other:
        slave.initialize(**parameters)
        run(slave, 0)  # leave the rest state
        state = slave.fmu.getFMUstate()
        reference = run(slave, 5)
        slave.fmu.setFMUstate(state)
        assert run(slave, 5) == reference
        blob = slave.fmu.serializeFMUstate(state)
        slave.fmu.freeFMUstate(state)
        other.initialize()  # default parameters: the serialized state brings its own
        restored = other.fmu.deSerializeFMUstate(blob)
        other.fmu.setFMUstate(restored)
        other.fmu.freeFMUstate(restored)
        assert run(other, 5) == reference


# ---- failures -----------------------------------------------------------------------------------
@pytest.mark.parametrize(("name", "parameter", "value"), [
    ("Swimmer", "m1", -1.0), ("Swimmer", "ell", 0.0), ("Swimmer", "cN", math.nan),
    ("Swimmer4", "m", -1.0), ("Swimmer5", "k", math.inf), ("Swimmer5", "d", 0.0),
    ("FirstOrder", "T", 0.0), ("FirstOrder", "k", math.inf),
    ("Rio", "f_o", -2.0), ("Rio", "g", math.nan), ("Sine", "f", math.nan),
])
def test_bad_parameter_is_refused_at_initialization_naming_it(open_slave, name, parameter, value):
    with open_slave(name) as slave:
        with pytest.raises(FMICallException, match="fmi2ExitInitializationMode failed"):
            slave.initialize(**{parameter: value})
    assert any(f"{parameter} must be" in message for message in slave.messages), slave.messages


REFUSE_REPEATEDLY = """
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from orchestrator.fmi import free_slave
md, unzipped = read_model_description(sys.argv[1]), extract(sys.argv[1])
for i in range(30):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName=f"lag{i}")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([next(v.valueReference for v in md.modelVariables if v.name == "T")], [0.0])
    try:
        fmu.exitInitializationMode()
    except Exception:
        pass
    free_slave(fmu)
    gc.collect()
    garbage = [object() for _ in range(10000)]
"""


def test_refused_instances_can_be_freed_without_corrupting_the_host(built_fmus):
    # pythonfmu 0.7 releases a failing slave twice; blocks/pythonfmu_block_support.py compensates (else: SIGSEGV)
    done = subprocess.run([sys.executable, "-c", REFUSE_REPEATEDLY, str(built_fmus["FirstOrder"])],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


INSTANTIATE_REPEATEDLY = """
import gc, sys
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
for path in sys.argv[1:]:
    md, unzipped = read_model_description(path), extract(path)
    for i in range(12):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                        instanceName=f"swimmer{i}")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.doStep(0.0, 0.01)
        fmu.terminate()
        fmu.freeInstance()
        gc.collect()
"""


def test_swimmer_blocks_can_be_instantiated_again_and_again_in_one_process(built_fmus):
    # pythonfmu 0.7 steals a reference to the script's module dict per instance; blocks/swimmer_slave.py
    # compensates (else the second instance fails: "module has no attribute 'Swimmer'")
    paths = [str(built_fmus[name]) for name in ("Swimmer", "Swimmer4", "Swimmer5")]
    done = subprocess.run([sys.executable, "-c", INSTANTIATE_REPEATEDLY, *paths], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.parametrize(("name", "bad_input"), [
    ("Swimmer", math.nan), ("Swimmer5", math.inf), ("FirstOrder", math.inf), ("Rio", math.nan)])
def test_non_finite_state_discards_the_step_and_keeps_the_last_outputs(open_slave, name, bad_input):
    with open_slave(name) as slave:
        slave.initialize(**({"h": 1e3} if name == "Rio" else {}))
        slave.set("u", 1e-5)
        slave.fmu.doStep(0.0, 0.01)
        before = slave.get(*slave.outputs())
        slave.set("u", bad_input)
        with pytest.raises(FMICallException, match="discard"):
            slave.fmu.doStep(0.01, 0.01)
        assert slave.get(*slave.outputs()) == before
    assert any("not finite" in message for message in slave.messages)


# ---- conformance --------------------------------------------------------------------------------
@pytest.mark.parametrize("name", BLOCKS)
def test_model_description_passes_fmpy_validation_and_declares_state_support(built_fmus, name):
    assert validate_fmu(str(built_fmus[name])) == []
    md = read_model_description(str(built_fmus[name]))
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.needsExecutionTool
    for v in md.modelVariables:  # a unit in brackets, or a generic port that says it has none
        stated = re.search(r"\[[^\]]+\]", v.description or "") or re.search(r"unit", v.description or "")
        assert stated or v.type != "Real", f"{v.name}: its description names no unit"
        if v.causality == "output":
            assert v.initial == "exact", v.name
    # outputs come from the state alone: feedback loops through these blocks are not algebraic
    assert all(unknown.dependencies == [] for unknown in md.outputs)


@pytest.mark.parametrize("name", BLOCKS)
def test_fmutool_check_is_clean(built_fmus, name):
    done = subprocess.run([BIN / "fmutool", "-input", built_fmus[name], "-check"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("name", BLOCKS)
def test_runs_alone_with_fmpy_simulate(built_fmus, tmp_path, name):
    out = tmp_path / f"{name}.csv"
    done = subprocess.run([BIN / "fmpy", "simulate", built_fmus[name], "--output-file", out],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
    with out.open() as f:
        rows = list(csv.reader(f))
    md = read_model_description(str(built_fmus[name]))
    assert float(rows[-1][0]) == pytest.approx(float(md.defaultExperiment.stopTime))
    assert all(math.isfinite(float(x)) for x in rows[-1])
