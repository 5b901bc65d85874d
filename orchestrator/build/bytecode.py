"""Compiled bytecode for the Python files an FMU carries, so that no run compiles them again.

An FMU is unpacked into a new folder for every instance, where no `__pycache__` survives: every
`orchestrator run` (and every sweep worker) compiled the slave script and the bundled pythonfmu
package from source. The archive therefore carries one hash-checked pyc (PEP 552) per module, for
the Python that built it: the import system uses it only if the source's hash matches, and other
Python versions look for their own cache tag and ignore it. Hash-based, not timestamp-based,
because unzipping does not keep modification times.
"""

from __future__ import annotations

import importlib.util
import marshal
import sys
from pathlib import PurePosixPath

CHECK_SOURCE = 0b11  # flags: hash-based, checked against the source on every import


def pyc_entry(name: str) -> str | None:
    """The archive path of the cached bytecode for `name` (None if it is no Python source or
    the interpreter caches no bytecode)."""
    path = PurePosixPath(name)
    tag = sys.implementation.cache_tag
    if path.suffix != ".py" or tag is None:
        return None
    return str(path.parent / "__pycache__" / f"{path.stem}.{tag}.pyc")


def pyc_bytes(name: str, source: bytes) -> bytes:
    """A checked-hash pyc of `source` (SyntaxError propagates: a block that does not compile
    does not build)."""
    code = compile(source, name, "exec", dont_inherit=True)
    header = importlib.util.MAGIC_NUMBER + CHECK_SOURCE.to_bytes(4, "little")
    return header + importlib.util.source_hash(source) + marshal.dumps(code)
