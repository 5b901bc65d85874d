"""Freeing an fmpy slave so that no FMU library writes into freed memory at process exit.

pythonfmu 0.7's export library (every pythonfmu FMU's binary) keeps a static
`std::shared_ptr<PyState> pyState`, set at the first fmi2Instantiate. Its C++ destructor is
registered with __cxa_atexit; a second release, `pyState = nullptr` in the exported
`finalizePythonInterpreter`, runs from the library's ELF destructor. When dlclose really unloads
the library the ELF destructor runs first and all is well. But the first pythonfmu library a
process loads also defines the STB_GNU_UNIQUE symbols of libstdc++ (regex tables, make_shared tag)
that every later copy binds to, so glibc marks it NODELETE: fmpy's dlclose leaves it loaded. At
exit, __run_exit_handlers then destroys the shared_ptr and frees its 128-byte block, and _dl_fini
afterwards runs `pyState = nullptr` on the dead object: it decrements the use count inside the
freed block (and would call through its freed vtable if that word read 1). Where the block sits
in the unsorted bin, the next free() (OpenBLAS's gotoblas_quit joining its threads) aborts with
"free(): corrupted unsorted chunks"; elsewhere the write goes unnoticed.

So before the library is closed, while its `pyState` is alive, it is released through the
library's own `finalizePythonInterpreter`: both later releases then see an empty shared_ptr.
Releasing it early is safe: with Python already running, PyState never owned the interpreter
(it calls Py_Finalize only if it ran Py_Initialize), so releasing it only joins its helper
thread, which ended at start-up; and every FmuInstance loads its own copy of the library (its own
unzip folder), so no other instance of that copy is left to need it.
"""

from __future__ import annotations

PYTHONFMU_RELEASE = "finalizePythonInterpreter"  # extern "C" in pythonfmu's export library


def free_slave(slave) -> None:
    """fmi2FreeInstance, then unload_library. Use instead of fmpy's `freeInstance`, which closes
    the library without releasing pythonfmu's guard first."""
    slave.fmi2FreeInstance(slave.component)
    unload_library(slave)


def unload_library(slave) -> None:
    """Close the library of a slave whose instance is freed (or was never created)."""
    release_python_guard(slave)
    slave.freeLibrary()


def release_python_guard(slave) -> None:
    """Release a pythonfmu library's static PyState while it is alive; nothing for other FMUs.
    Also for a library that must stay loaded (an instance after fmi2Fatal may not be freed): a
    library still loaded at exit is exactly the case that writes into freed memory."""
    release = getattr(slave.dll, PYTHONFMU_RELEASE, None)  # ctypes: None where the symbol is absent
    if release is not None:
        release.argtypes, release.restype = [], None
        release()
