"""The Dask worker plugin that ships files (FMUs) to every worker; imported only with --dask."""

from __future__ import annotations

import hashlib

from distributed.diagnostics.plugin import WorkerPlugin

from .shipping import remove_shipped_files, store_shipped_file


class ShippedFiles(WorkerPlugin):
    """Carries {digest: (file name, bytes)}; each worker stores them once, also when it joins or
    restarts after registration."""

    def __init__(self, files: dict[str, tuple[str, bytes]]):
        self.files = files
        # one plugin per set of files: concurrent sweeps on one cluster do not replace each other's
        self.name = "orchestrator-files-" + hashlib.sha256("".join(sorted(files)).encode()).hexdigest()[:16]

    def setup(self, worker) -> None:
        for digest, (name, data) in self.files.items():
            store_shipped_file(digest, name, data)

    def teardown(self, worker) -> None:
        remove_shipped_files()
