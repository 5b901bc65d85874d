"""Built FMUs carry hash-checked bytecode of their Python files: an unpacked FMU imports without
compiling anything, and an edited source is compiled again rather than trusted to its old pyc."""

from __future__ import annotations

import importlib.util
import marshal
import subprocess
import sys
import zipfile

from orchestrator.build.bytecode import pyc_entry

# Imports `module` from `folder` and prints the sources the import system compiled on the way.
IMPORT_AND_LIST_COMPILED = """
import importlib._bootstrap_external as external, sys
compiled, original = [], external.SourceLoader.source_to_code
def spy(self, data, path, **kw):
    compiled.append(path.rsplit('/', 1)[-1])
    return original(self, data, path, **kw)
external.SourceLoader.source_to_code = spy
sys.dont_write_bytecode = True
sys.path.insert(0, sys.argv[1])
__import__(sys.argv[2])
print(' '.join(compiled))
"""


def test_every_bundled_python_file_has_a_matching_checked_pyc(built_fmus):
    for name, fmu in built_fmus.items():
        with zipfile.ZipFile(fmu) as archive:
            sources = [entry for entry in archive.namelist() if entry.endswith(".py")]
            assert any(entry == f"resources/{name}.py" for entry in sources), name
            for entry in sources:
                source, pyc = archive.read(entry), archive.read(pyc_entry(entry))
                assert pyc[:4] == importlib.util.MAGIC_NUMBER, entry
                assert int.from_bytes(pyc[4:8], "little") == 0b11, entry  # hash-based, checked
                assert pyc[8:16] == importlib.util.source_hash(source), entry
                expected = compile(source, entry, "exec", dont_inherit=True)  # not this module's __future__
                assert marshal.loads(pyc[16:]).co_code == expected.co_code, entry


def _compiled_on_import(folder, module: str) -> list[str]:
    done = subprocess.run([sys.executable, "-c", IMPORT_AND_LIST_COMPILED, str(folder), module],
                          capture_output=True, text=True, check=True)
    return done.stdout.split()


def test_an_unpacked_fmu_imports_without_compiling_and_an_edited_source_is_recompiled(built_fmus, tmp_path):
    with zipfile.ZipFile(built_fmus["Swimmer"]) as archive:
        archive.extractall(tmp_path)
    resources = tmp_path / "resources"
    assert _compiled_on_import(resources, "Swimmer") == []
    script = resources / "swimmer_slave.py"
    script.write_text(script.read_text() + "\nEDITED = True\n")
    assert _compiled_on_import(resources, "Swimmer") == ["swimmer_slave.py"]
