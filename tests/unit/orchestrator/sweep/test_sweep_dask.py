"""Sweeps on Dask: LocalCluster of 2 worker processes, FMUs shipped by content hash, a killed
worker, and the messages when Dask is missing or the address is wrong."""

from __future__ import annotations

import hashlib
import os
import signal
import stat
import sys
import threading
import time

import pytest

distributed = pytest.importorskip("distributed")  # the `dask` extra; part of the `test` extra

from test_sweep import SHORT_SWEEP, write  # noqa: E402

from orchestrator.errors import UserError  # noqa: E402
from orchestrator.loading import load_sweep  # noqa: E402
from orchestrator.sweep import CACHE_FOLDER, run_sweep  # noqa: E402
from orchestrator.sweep.cache import file_digest  # noqa: E402
from orchestrator.sweep.executors import shipping  # noqa: E402
from orchestrator.sweep.executors.dask import DaskExecutor  # noqa: E402


@pytest.fixture(scope="module")
def short_sweep(built_fmus, tmp_path_factory):
    return load_sweep(write(tmp_path_factory.mktemp("sweep"), SHORT_SWEEP))


@pytest.fixture(scope="module")
def serial_rows(short_sweep, tmp_path_factory):
    return run_sweep(short_sweep, tmp_path_factory.mktemp("serial"), workers=1, progress=False).rows


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=40) as local:
        yield local


def test_dask_local_cluster_gives_the_rows_of_one_worker(short_sweep, serial_rows, tmp_path):
    summary = run_sweep(short_sweep, tmp_path, dask="local:2", progress=False)
    assert summary.rows == serial_rows


def _digest_of_shipped(digest: str) -> tuple[str, str, int]:
    path = shipping.shipped_file(digest)
    return str(path), hashlib.sha256(path.read_bytes()).hexdigest(), stat.S_IMODE(path.parent.parent.stat().st_mode)


def _shipped_here() -> list[str]:
    return sorted(p.name for p in shipping._store().iterdir())


def test_fmus_are_shipped_to_every_worker_and_found_by_content_hash(short_sweep, cluster):
    fmus = {file_digest(c.fmu): c.fmu for c in short_sweep.scenario.components.values()}
    with DaskExecutor(cluster.scheduler_address, fmus) as executor:
        found = dict(executor.map_unordered(_digest_of_shipped, {d[:8]: d for d in fmus}))
        on_each_worker = executor._client.run(_shipped_here)
    for digest, fmu in fmus.items():
        path, content, mode = found[digest[:8]]
        assert content == digest and path.endswith(f"{digest}/{fmu.name}")
        assert not path.startswith(str(fmu.parent))  # the worker's copy, not the client's file
        assert mode == 0o700  # in a folder private to the worker process, made by it
    assert len(on_each_worker) == 2
    for names in on_each_worker.values():
        assert set(fmus) <= set(names)


def test_a_killed_dask_worker_is_replaced_and_the_sweep_completes(short_sweep, serial_rows, cluster, tmp_path):
    client = distributed.Client(cluster)
    pids = list(client.run(os.getpid).values())
    client.close()
    killed, sweep_done = {}, threading.Event()

    def kill_one_worker_after_the_first_result():
        while not sweep_done.is_set():
            done = len(list((tmp_path / CACHE_FOLDER).glob("*.json")))
            if done >= 1:
                os.kill(pids[0], signal.SIGKILL)
                killed.update(done=done)
                return
            time.sleep(0.01)

    killer = threading.Thread(target=kill_one_worker_after_the_first_result)
    killer.start()
    try:
        summary = run_sweep(short_sweep, tmp_path, dask=cluster.scheduler_address, progress=False)
    finally:
        sweep_done.set()
        killer.join()
    assert killed and killed["done"] < len(short_sweep.variants)
    assert summary.rows == serial_rows


def test_missing_dask_is_a_clear_user_error(short_sweep, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    with pytest.raises(UserError, match=r"--dask needs the optional Dask extra: pip install -e '\.\[dask\]'"):
        run_sweep(short_sweep, tmp_path, dask="local:2", progress=False)


@pytest.mark.parametrize(
    ("address", "message"),
    [
        ("local:0", "expected local:N with N >= 1 worker processes"),
        ("local:two", "expected local:N with N >= 1 worker processes"),
        ("local", "missing port number; expected tcp://host:port or local:N"),
        ("http://host:1", "unknown address scheme 'http'.*; expected tcp://host:port or local:N"),
    ],
)
def test_a_bad_address_is_a_user_error(short_sweep, tmp_path, address, message):
    with pytest.raises(UserError, match=rf"^--dask {address}: {message}$"):
        run_sweep(short_sweep, tmp_path, dask=address, progress=False)
