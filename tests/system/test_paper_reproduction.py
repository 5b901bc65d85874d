"""The paper suite on reduced grids (`--quick`), held against the same tolerances as the full run."""

import pytest

from antiresonance.paper.suite import run_suite
from orchestrator.cli import main
from orchestrator.cli.reproduce import default_suite, load_suite

FIGURES = ("fig2_time_response", "fig3_bode", "fig4_acceleration", "fig5_swimming", "fig6_mass", "fig7_rio")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    suite, _ = load_suite(default_suite())
    out = tmp_path_factory.mktemp("reproduce")
    return run_suite(suite, default_suite().parent, out, quick=True, workers=2, progress=False), out


@pytest.mark.parametrize("where", ["Fig. 2", "Fig. 3", "Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "§4"])
def test_claims_of_each_figure_hold(quick, where):
    outcome, _ = quick
    claims = [c for c in outcome.claims if c.where == where]
    assert claims, f"no claim checked for {where}"
    failed = [f"{c.quantity}: here {c.here}, paper {c.paper} ({c.tolerance}, {c.source})"
              for c in claims if not c.passed]
    assert not failed, "\n".join(failed)


def test_report_and_figures_are_written(quick):
    outcome, out = quick
    report = (out / "report.md").read_text()
    assert f"{len(outcome.claims)} of {len(outcome.claims)} claims pass" in report
    assert report.count("| pass |") == len(outcome.claims)
    for name in FIGURES:
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name


def test_reproduce_refuses_a_broken_suite_file(tmp_path, capsys):
    suite = tmp_path / "suite.toml"
    suite.write_text('entry = "antiresonance.paper.nowhere:reproduce"\n')
    assert main(["reproduce", "--suite", str(suite), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "suite.toml" in err and "antiresonance.paper.nowhere" in err and "Traceback" not in err
