"""Resume: a content-addressed cache of finished sweep variants, one small JSON file each.

The key hashes what decides a variant's result: the scenario after the variant's overrides (its
components' FMU contents and parameter values, connections, experiment, recording), the swept
values and the metric definitions. A file path or a sweep file's layout does not enter it, so
renaming a folder or reordering the grid still finds the finished variants. Only successful
variants are kept: a failed one is tried again on the next run. Files are written atomically as
each variant finishes, so an interrupted sweep loses at most the variants that were running.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from .scenario import Scenario

CACHE_FOLDER = ".sweep-cache"
FORMAT = 1  # bump when what a record holds, or how metrics are computed, changes


def file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes (cached on path, size and modification time)."""
    stat = Path(path).stat()
    return _file_digest(str(Path(path).resolve()), stat.st_size, stat.st_mtime_ns)


@functools.lru_cache(maxsize=64)
def _file_digest(path: str, _size: int, _mtime_ns: int) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as source:
        for block in iter(lambda: source.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def variant_key(scenario: Scenario, values: dict[str, float], metrics: list) -> str:
    content = {
        "format": FORMAT,
        "components": {name: {"fmu": file_digest(c.fmu), "parameters": c.parameters}
                       for name, c in sorted(scenario.components.items())},
        "connections": sorted(str(c) for c in scenario.connections),
        "experiment": dataclasses.asdict(scenario.experiment),
        "record": scenario.record,
        "record_interval": scenario.record_interval,
        "values": values,
        "metrics": [dataclasses.asdict(metric) for metric in metrics],
    }
    text = json.dumps(content, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


class SweepCache:
    """Finished variants under `folder` (usually OUT/.sweep-cache), keyed by `variant_key`."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def _file(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def get(self, key: str) -> dict[str, Any] | None:
        try:
            record = json.loads(self._file(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):  # missing, or unreadable (then it is simply recomputed)
            return None
        return record if isinstance(record, dict) and record.get("status") == "ok" else None

    def put(self, key: str, record: dict[str, Any]) -> None:
        if record.get("status") != "ok":
            return
        self.folder.mkdir(parents=True, exist_ok=True)
        fd, temporary = tempfile.mkstemp(dir=self.folder, prefix=".part-")
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as out:
                json.dump(record, out)
            os.replace(temporary, self._file(key))
        except BaseException:
            os.unlink(temporary)
            raise

    def __len__(self) -> int:
        return sum(1 for _ in self.folder.glob("*.json")) if self.folder.is_dir() else 0
