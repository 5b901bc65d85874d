"""A scenario is an object, not its file's text: what is changed in memory stays changed, and a
sweep reads its files and validates its scenario once, however many variants it has."""

import tomllib

import pytest

from orchestrator.loading import load_scenario, load_sweep
from orchestrator.sweep.run import run_sweep
from orchestrator.validate.scenario import _Validator as Validator
from tests.fixtures.paths import SCENARIOS

FIG2 = SCENARIOS / "fig2_sine_2hz.toml"


@pytest.fixture
def fig2(built_fmus):
    return load_scenario(FIG2)


def test_experiment_changes_survive_overrides(fig2):
    short = fig2.with_experiment(stop=1.0, step=5e-4)
    later = short.with_overrides({}).with_overrides({"source.f": 3.0})
    assert (later.experiment.stop, later.experiment.step) == (1.0, 5e-4)
    assert later.components["source"].parameters["f"] == 3.0
    assert fig2.experiment.stop == 10.0 and fig2.components["source"].parameters["f"] == 2.0  # frozen


def test_overrides_accumulate_and_later_ones_win(fig2):
    changed = fig2.with_overrides({"source.f": 3.0}).with_overrides({"source.amplitude": 1e-5})
    changed = changed.with_overrides({"source.f": 4.0})
    assert dict(changed.components["source"].parameters) == {"amplitude": 1e-5, "f": 4.0}
    assert dict(changed.overrides) == {"source.f": 4.0, "source.amplitude": 1e-5}


def _write_sweep(folder, n_variants: int):
    values = ", ".join(str(1.0 + 0.25 * i) for i in range(n_variants))
    path = folder / "short.toml"
    path.write_text(f'scenario = "{FIG2.as_posix()}"\n[experiment]\nstop = 1.0\n'
                    f'[vary]\n"source.f" = [{values}]\n'
                    '[metrics]\nspeed = { kind = "mean_abs", signal = "plant.vx", window = 1.0, '
                    'frequency = "source.f" }\n')
    return path


def test_sweep_experiment_survives_in_every_variant(built_fmus, tmp_path):
    sweep = load_sweep(_write_sweep(tmp_path, 3))
    assert sweep.scenario.with_overrides({}).experiment.stop == 1.0
    for variant in sweep.variants:
        scenario = sweep.variant_scenario(variant)
        assert scenario.experiment.stop == 1.0
        assert scenario.components["source"].parameters["f"] == variant.values["source.f"]


def test_eight_variant_sweep_parses_once_and_validates_once(built_fmus, tmp_path, monkeypatch):
    parsed, validated = [], []
    real_loads, real_validate = tomllib.loads, Validator.scenario
    monkeypatch.setattr(tomllib, "loads", lambda text, **kw: parsed.append(text) or real_loads(text, **kw))
    monkeypatch.setattr(Validator, "scenario", lambda self, *a: validated.append(self.spec) or real_validate(self, *a))
    sweep_path = _write_sweep(tmp_path, 8)
    summary = run_sweep(load_sweep(sweep_path), tmp_path / "out", workers=1, progress=False)
    assert len(summary.rows) == 8 and all(row["status"] == "ok" for row in summary.rows)
    assert sorted(parsed) == sorted([sweep_path.read_text(), FIG2.read_text()])  # each file once
    assert len(validated) == 1
