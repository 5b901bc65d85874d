"""Ctrl-C during `orchestrator run` keeps and writes every row computed until then."""

import signal
import subprocess
import sys
import time
from pathlib import Path

SCENARIO = Path(__file__).resolve().parents[1] / "scenarios" / "rio_negative_lag.toml"


def test_interrupted_run_writes_the_rows_so_far(built_fmus, tmp_path):
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(SCENARIO), "--out", str(tmp_path),
                             "--no-plot"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)  # start-up and a part of the 40 s run (about 2.5 s of wall time in all)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode != 0, "the run finished before the interrupt; lengthen the scenario"
    assert "interrupted at t =" in err and "Traceback" not in err
    rows = (tmp_path / "result.csv").read_text().splitlines()
    assert 2 < len(rows) < 40_002  # header + initial row + some steps, not all of them
    last_time = float(rows[-1].split(",")[0])
    assert 0 < last_time < 40
