"""Every C conformance FMU run alone by the orchestrator (as `orchestrator run X.fmu` does, from
its DefaultExperiment) and by `fmpy.simulate_fmu` with the same start values and output interval:
the same times and, for every output of every type fmpy records, the same values: Integers,
Booleans and Enumerations exactly, Reals to 1e-12. (fmpy steps by t_k+1 - t_k, the orchestrator by
h from t0 + k h: step sizes that differ in the last bit, which FMUs that integrate over the step
or keep their own time carry into the last bits of their outputs.)"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from orchestrator.loading import load_scenario
from orchestrator.master import run
from tests.fixtures.c_fmus.build import fmu_names

START = {"TypesPassThrough": {"real_in": -1.25, "int_in": 9, "bool_in": True, "enum_in": 2},
         "ResourceReader": {"u": 2.0}, "Feedthrough": {"u": 3.0, "k": 2.0, "c": -1.0},
         "LinearSystem": {"u": 1.0, "x_start": 0.5}, "LinearSystemNoState": {"u": 1.0, "a": -2.0},
         "Units": {"angle_in": 0.5, "torque": 2.0}, "BouncingBall": {"e": 0.8}, "Counter": {"stop_at": 0.75},
         "Accumulator": {"x": -2.0, "n": 3, "u": 0.25}}


@pytest.mark.parametrize("name", fmu_names(None))  # FMI 2.0 and 3.0
def test_each_fmu_alone_gives_the_rows_of_simulate_fmu(c_fmus, name):
    fmu = c_fmus[name]
    scenario = load_scenario(fmu, START.get(name, {}))
    result = run(scenario)
    step = float(read_model_description(str(fmu)).defaultExperiment.stepSize)
    assert scenario.experiment.step == step
    reference = simulate_fmu(str(fmu), start_values=START.get(name, {}), output_interval=step)
    assert np.array_equal(result.time, reference["time"]), name
    recorded = [n for n in reference.dtype.names if n != "time"]
    outputs = [c.split(".", 1)[1] for c in result.columns[1:] if c not in result.strings]
    assert sorted(recorded) == sorted(outputs)  # fmpy records every output but Strings
    for output in recorded:
        ours, theirs = result[f"{name}.{output}"], reference[output].astype(float)
        if reference.dtype[output] == np.float64:
            np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-12, err_msg=f"{name}.{output}")
        else:
            assert np.array_equal(ours, theirs), f"{name}.{output}"
