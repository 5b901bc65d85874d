"""Worker processes that instantiate and free pythonfmu FMUs many times exit cleanly.

pythonfmu's export library releases its static PyState a second time at process exit, from freed
memory, unless the orchestrator released it first (orchestrator/fmi/teardown.py). glibc notices
that write only now and then ("free(): corrupted unsorted chunks"). With the tunable
glibc.malloc.mmap_threshold=0 every allocation is its own mapping, unmapped when freed, so a write
into freed memory faults every time: the worker dies with SIGSEGV (exit code -11) instead of
corrupting the heap silently. (MALLOC_CHECK_=3 would not see it: since glibc 2.34 it needs
libc_malloc_debug.so preloaded, and it checks overruns of live blocks, not writes after free.)
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import pytest

from tests.fixtures.paths import ROOT
from tests.fixtures.test_fmus import build_test_fmus

FREED_MEMORY_FAULTS = {"GLIBC_TUNABLES": "glibc.malloc.mmap_threshold=0"}
HEAP_TROUBLE = re.compile(r"corrupted|free\(\)|malloc\(\)|double free|Segmentation|Abort|Fatal Python error",
                          re.IGNORECASE)

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc tunables and linux64 binaries")


def _run_workers(*args: str) -> tuple[list[int], str]:
    env = {**os.environ, **FREED_MEMORY_FAULTS}
    proc = subprocess.run([sys.executable, "-m", "tests.fixtures.fmu_cycles", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1]), proc.stderr


@pytest.mark.timeout(120)
def test_workers_exit_cleanly_after_many_instantiate_free_cycles(built_fmus):
    fmus = [str(built_fmus[name]) for name in ("Rio", "Swimmer", "FirstOrder", "Sine")]
    exit_codes, stderr = _run_workers("--workers", "2", "--cycles", "6", *fmus)
    assert exit_codes == [0, 0], stderr
    assert not HEAP_TROUBLE.search(stderr), stderr


@pytest.mark.timeout(120)
def test_a_worker_whose_fmu_failed_fatally_exits_cleanly():
    # after fmi2Fatal the instance may not be freed, so its library stays loaded until exit
    probe = str(build_test_fmus()["OrchTestProbe"])
    exit_codes, stderr = _run_workers("--workers", "1", "--cycles", "0", "--fatal", probe)
    assert exit_codes == [0], stderr
    assert not HEAP_TROUBLE.search(stderr), stderr
