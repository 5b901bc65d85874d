"""Ctrl-C during `orchestrator run` keeps and writes every row computed until then."""

import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_interrupted_run_writes_the_rows_so_far(built_fmus, tmp_path):
    # the RIO loop made 400 s long (about 25 s of wall time): the interrupt surely lands mid-run
    text = (ROOT / "scenarios" / "rio_negative_lag.toml").read_text()
    text = text.replace("../fmus/", f"{ROOT / 'fmus'}/").replace("stop = 40.0", "stop = 400.0")
    assert "stop = 400.0" in text
    scenario = tmp_path / "long.toml"
    scenario.write_text(text)
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(scenario), "--out",
                             str(tmp_path / "out"), "--no-plot"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    time.sleep(5.0)  # start-up takes about 1 s
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode != 0, "the run finished before the interrupt; lengthen the scenario"
    assert "interrupted at t =" in err and "Traceback" not in err
    rows = (tmp_path / "out" / "result.csv").read_text().splitlines()
    assert 2 < len(rows) < 400_002  # header + initial row + some steps, not all of them
    last_time = float(rows[-1].split(",")[0])
    assert 0 < last_time < 400
