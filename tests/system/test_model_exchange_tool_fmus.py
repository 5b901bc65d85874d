"""Every FMU of ../shared/tool-fmus that has a Model Exchange interface (Dymola, OpenModelica,
Parker, the Reference Dahlquist: 12 of 28), run as Model Exchange through the master
(`kind = "model-exchange"`) and by fmpy.simulate_fmu(fmi_type="ModelExchange") with the same
tolerance (the DefaultExperiment's, else 1e-5) on the same grid: every output within 10 tolerances
of its scale (the largest measured: 5.5, Dahlquist)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

from orchestrator.fmi import read_model_info
from orchestrator.loading import parse_scenario
from orchestrator.master import run
from tests.fixtures.tool_fmus import CORPUS, corpus

if not (CORPUS / "manifest.json").is_file():
    pytest.skip(f"no corpus of tool FMUs at {CORPUS}", allow_module_level=True)

WITH_ME = [entry["path"] for entry in corpus() if read_model_info(entry["path"]).me is not None]


def test_the_corpus_has_its_model_exchange_fmus():
    assert len(WITH_ME) == 12


@pytest.mark.parametrize("path", WITH_ME, ids=[p.stem for p in WITH_ME])
def test_a_tool_fmu_run_as_model_exchange_agrees_with_fmpy(path: Path, tmp_path):
    experiment = read_model_info(path).default_experiment
    start, stop = experiment.get("start", 0.0), experiment.get("stop", 1.0)
    step, tolerance = experiment.get("step") or (stop - start) / 500, experiment.get("tolerance") or 1e-5
    text = (f'[components.m]\nfmu = "{path.as_posix()}"\nkind = "model-exchange"\n'
            f"[experiment]\nstart = {start!r}\nstop = {stop!r}\nstep = {step!r}\n")
    result = run(parse_scenario(text, tmp_path / "s.toml"), estimate=False)
    assert result.stopped is None and result.ended_by is None
    reference = simulate_fmu(str(path), fmi_type="ModelExchange", start_time=start, stop_time=stop,
                             output_interval=step, relative_tolerance=tolerance)
    np.testing.assert_allclose(result.time, np.asarray(reference["time"], dtype=float), rtol=1e-12, atol=1e-12)
    compared = [name for name in reference.dtype.names[1:] if f"m.{name}" in result.columns]
    assert compared, "no output in common"
    for name in compared:
        ours, theirs = np.asarray(result[f"m.{name}"], dtype=float), np.asarray(reference[name], dtype=float)
        scale = max(float(np.max(np.abs(theirs))), 1e-12)
        assert float(np.max(np.abs(ours - theirs))) <= 10 * tolerance * scale, name
