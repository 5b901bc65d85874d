"""CVode on the SUNDIALS 7 libraries fmpy ships, for the Model Exchange integrator (me_integrator).

The calls are bound here with prototypes of their own (never through fmpy's function objects,
whose argtypes fmpy's solver relies on): vectors, matrices and the callbacks' arguments are plain
addresses, so that an evaluation costs the FMI calls and little else. Set up as fmpy's solver is:
BDF, Newton with the dense linear solver, vector tolerances, a maximum step, root finding.
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable
from ctypes import CFUNCTYPE, POINTER, c_char_p, c_double, c_int, c_int64, c_long, c_void_p
from typing import Any

import numpy as np
from fmpy.sundials import libraries  # importing fmpy.sundials checks that SUNDIALS is version 7

_CV, _CORE, _NVEC = libraries.sundials_cvode, libraries.sundials_core, libraries.sundials_nvecserial
_MATRIX, _SOLVER = libraries.sundials_sunmatrixdense, libraries.sundials_sunlinsoldense

CV_BDF, CV_NORMAL, CV_ONE_STEP = 2, 1, 2
CV_SUCCESS, CV_TSTOP_RETURN, CV_ROOT_RETURN = 0, 1, 2
MAX_STEPS = 5000  # integrator steps in one segment before CVode gives up (CV_TOO_MUCH_WORK)
# CVode's negative flags by name (CVodeGetReturnFlagName allocates a string the caller must free)
FLAG_NAMES = {-k: f"CV_{name}" for k, name in enumerate(
    "TOO_MUCH_WORK TOO_MUCH_ACC ERR_FAILURE CONV_FAILURE LINIT_FAIL LSETUP_FAIL LSOLVE_FAIL RHSFUNC_FAIL "
    "FIRST_RHSFUNC_ERR REPTD_RHSFUNC_ERR UNREC_RHSFUNC_ERR RTFUNC_FAIL".split(), start=1)} | {
    -20: "CV_MEM_FAIL", -22: "CV_ILL_INPUT", -25: "CV_BAD_T", -27: "CV_TOO_CLOSE"}

# callbacks: f(t, y, ydot, user_data) and g(t, y, gout, user_data), every pointer an address
RHS = CFUNCTYPE(c_int, c_double, c_void_p, c_void_p, c_void_p)
ROOTS = CFUNCTYPE(c_int, c_double, c_void_p, c_void_p, c_void_p)
ERROR_HANDLER = CFUNCTYPE(None, c_int, c_char_p, c_char_p, c_char_p, c_int, c_void_p, c_void_p)


def _bind(library: ctypes.CDLL, name: str, restype: Any, *argtypes: Any) -> Any:
    return CFUNCTYPE(restype, *argtypes)((name, library))


_P = c_void_p
_context_create = _bind(_CORE, "SUNContext_Create", c_int, c_int, POINTER(c_void_p))
_context_free = _bind(_CORE, "SUNContext_Free", c_int, POINTER(c_void_p))
_clear_handlers = _bind(_CORE, "SUNContext_ClearErrHandlers", c_int, _P)
_push_handler = _bind(_CORE, "SUNContext_PushErrHandler", c_int, _P, ERROR_HANDLER, _P)
_get_logger = _bind(_CORE, "SUNContext_GetLogger", c_int, _P, POINTER(c_void_p))
_log_warnings_to = _bind(_CORE, "SUNLogger_SetWarningFilename", c_int, _P, c_char_p)
_new_vector = _bind(_NVEC, "N_VNew_Serial", _P, c_int64, _P)
_destroy_vector = _bind(_CORE, "N_VDestroy", None, _P)
_dense_matrix = _bind(_MATRIX, "SUNDenseMatrix", _P, c_int64, c_int64, _P)
_destroy_matrix = _bind(_CORE, "SUNMatDestroy", None, _P)
_dense_solver = _bind(_SOLVER, "SUNLinSol_Dense", _P, _P, _P, _P)
_free_solver = _bind(_CORE, "SUNLinSolFree", c_int, _P)
_create = _bind(_CV, "CVodeCreate", _P, c_int, _P)
_init = _bind(_CV, "CVodeInit", c_int, _P, RHS, c_double, _P)
_reinit = _bind(_CV, "CVodeReInit", c_int, _P, c_double, _P)
_tolerances = _bind(_CV, "CVodeSVtolerances", c_int, _P, c_double, _P)
_root_init = _bind(_CV, "CVodeRootInit", c_int, _P, c_int, ROOTS)
_set_linear_solver = _bind(_CV, "CVodeSetLinearSolver", c_int, _P, _P, _P)
_set_max_step = _bind(_CV, "CVodeSetMaxStep", c_int, _P, c_double)
_set_max_steps = _bind(_CV, "CVodeSetMaxNumSteps", c_int, _P, c_long)
_no_inactive_root_warning = _bind(_CV, "CVodeSetNoInactiveRootWarn", c_int, _P)
_set_stop_time = _bind(_CV, "CVodeSetStopTime", c_int, _P, c_double)
_cvode = _bind(_CV, "CVode", c_int, _P, c_double, _P, _P, c_int)
_get_dky = _bind(_CV, "CVodeGetDky", c_int, _P, c_double, c_int, _P)
_get_current_time = _bind(_CV, "CVodeGetCurrentTime", c_int, _P, _P)
_free = _bind(_CV, "CVodeFree", None, POINTER(c_void_p))


def vector_data(vector: int) -> int:
    """The address of a serial N_Vector's values: its content's `data` (after sunindextype length
    and sunbooleantype own_data, padded to 8 bytes)."""
    content = c_void_p.from_address(vector).value or 0
    return c_void_p.from_address(content + 16).value or 0


class Cvode:
    """One CVode integrator of `n` states (n >= 1) and `nz` root functions. `rhs(t, y, ydot)` and
    `roots(t, y, gout)` get the addresses of the values and return 0, > 0 for a recoverable failure
    (CVode retries with a shorter step) or < 0; an exception in them counts as < 0. `x` and
    `abstol` are numpy views of the solution and of the absolute tolerances; `message` is CVode's
    last error."""

    def __init__(self, n: int, nz: int, rhs: Callable[[float, int, int], int],
                 roots: Callable[[float, int, int], int], reltol: float, max_step: float):
        self.reltol, self.message = reltol, ""
        self._context, self._memory = c_void_p(), c_void_p()
        self._vectors: list[int] = []
        self._matrix: int | None = None
        self._solver: int | None = None
        self._callbacks = (RHS(_rhs_callback(rhs, self._raised)), ROOTS(_roots_callback(roots, self._raised)),
                           ERROR_HANDLER(self._on_error))
        self._tret = c_double()
        self._p_tret = ctypes.addressof(self._tret)
        try:
            self._create(n, nz, max_step)
        except BaseException:
            self.free()
            raise

    def _create(self, n: int, nz: int, max_step: float) -> None:
        _check(_context_create(0, ctypes.byref(self._context)), "SUNContext_Create")
        context = self._context.value or 0
        # errors to _on_error only (not the default printer to stderr), warnings ("t + h = t on the
        # next step", to stdout by default) nowhere
        _check(_clear_handlers(context), "SUNContext_ClearErrHandlers")
        _check(_push_handler(context, self._callbacks[2], None), "SUNContext_PushErrHandler")
        logger = c_void_p()
        _check(_get_logger(context, ctypes.byref(logger)), "SUNContext_GetLogger")
        _check(_log_warnings_to(logger, os.devnull.encode()), "SUNLogger_SetWarningFilename")
        self._x, self._abstol = self._vector(n, context), self._vector(n, context)
        self.x = np.ctypeslib.as_array((c_double * n).from_address(vector_data(self._x)))
        self.abstol = np.ctypeslib.as_array((c_double * n).from_address(vector_data(self._abstol)))
        self.x[:], self.abstol[:] = 0.0, self.reltol
        self._memory = c_void_p(_create(CV_BDF, context))
        if not self._memory:
            raise MemoryError("CVodeCreate")
        memory = self._memory.value
        _check(_init(memory, self._callbacks[0], 0.0, self._x), "CVodeInit")
        _check(_tolerances(memory, self.reltol, self._abstol), "CVodeSVtolerances")
        if nz:
            _check(_root_init(memory, nz, self._callbacks[1]), "CVodeRootInit")
            _check(_no_inactive_root_warning(memory), "CVodeSetNoInactiveRootWarn")
        self._matrix = _dense_matrix(n, n, context)
        self._solver = _dense_solver(self._x, self._matrix, context) if self._matrix else None
        if not self._solver:
            raise MemoryError("SUNDenseMatrix / SUNLinSol_Dense")
        _check(_set_linear_solver(memory, self._solver, self._matrix), "CVodeSetLinearSolver")
        _check(_set_max_steps(memory, MAX_STEPS), "CVodeSetMaxNumSteps")
        self.set_max_step(max_step)

    def _vector(self, n: int, context: int) -> int:
        vector = _new_vector(n, context)
        if not vector:
            raise MemoryError("N_VNew_Serial")
        self._vectors.append(vector)
        return vector

    def set_max_step(self, max_step: float) -> None:
        _check(_set_max_step(self._memory.value, max_step), "CVodeSetMaxStep")

    def _on_error(self, _line, function, _file, message, code, _user_data, _context) -> None:
        where = (function or b"").decode(errors="replace")
        said = f"{where}: {FLAG_NAMES.get(code, f'flag {code}')}: {(message or b'').decode(errors='replace')}"
        self.message = f"{self.message}; {said}" if self.message else said

    def _raised(self, exc: BaseException) -> None:
        self.message = f"the callback raised {exc!r}"

    def restart(self, t0: float, tstop: float) -> int:
        """From t0 on with the values in `x` and `abstol` (reltol * nominals), to stop at tstop:
        0, else CVode's flag."""
        memory = self._memory.value
        self.message = ""
        return (_reinit(memory, t0, self._x) or _tolerances(memory, self.reltol, self._abstol)
                or _set_stop_time(memory, tstop))

    def stop_at(self, tstop: float) -> int:
        """Go on from where the last segment ended, to stop at tstop: 0, else CVode's flag."""
        self.message = ""
        return _set_stop_time(self._memory.value, tstop)

    def current_time(self) -> float:
        """Where CVode's last integrator step ended (it may be past the last point it gave)."""
        _get_current_time(self._memory.value, self._p_tret)
        return self._tret.value

    def interpolate(self, t: float) -> int:
        """The states at t (within the last integrator step) into `x`: 0, else CVode's flag."""
        return _get_dky(self._memory.value, t, 0, self._x)

    def advance(self, tout: float, one_step: bool) -> tuple[int, float]:
        """(CVode's flag, the time reached): one integrator step, or up to tout (the stop time)."""
        flag = _cvode(self._memory.value, tout, self._x, self._p_tret, CV_ONE_STEP if one_step else CV_NORMAL)
        return flag, self._tret.value

    def free(self) -> None:
        """Release the solver, its vectors, matrix and context (idempotent)."""
        if self._memory:
            _free(ctypes.byref(self._memory))
            self._memory = c_void_p()
        if self._solver:
            _free_solver(self._solver)
            self._solver = None
        if self._matrix:
            _destroy_matrix(self._matrix)
            self._matrix = None
        while self._vectors:
            _destroy_vector(self._vectors.pop())
        if self._context:
            _context_free(ctypes.byref(self._context))
            self._context = c_void_p()



def _rhs_callback(rhs: Callable[[float, int, int], int],
                  raised: Callable[[BaseException], None]) -> Callable[[float, int, int, int], int]:
    """f(t, y, ydot, user_data) on N_Vector addresses -> rhs(t, values of y, values of ydot).
    CVode passes a few vectors of its own, allocated once: their values' addresses are kept."""
    data: dict[int, int] = {}
    lookup = data.get

    def callback(t: float, y: int, ydot: int, _user_data: int) -> int:
        try:
            return rhs(t, lookup(y) or data.setdefault(y, vector_data(y)),
                       lookup(ydot) or data.setdefault(ydot, vector_data(ydot)))
        except BaseException as exc:  # never through the C stack: CVode sees an unrecoverable failure
            raised(exc)
            return -1

    return callback


def _roots_callback(roots: Callable[[float, int, int], int],
                    raised: Callable[[BaseException], None]) -> Callable[[float, int, int, int], int]:
    """g(t, y, gout, user_data): y an N_Vector, gout the values' address already."""
    data: dict[int, int] = {}
    lookup = data.get

    def callback(t: float, y: int, gout: int, _user_data: int) -> int:
        try:
            return roots(t, lookup(y) or data.setdefault(y, vector_data(y)), gout)
        except BaseException as exc:
            raised(exc)
            return -1

    return callback


def _check(flag: int, function: str) -> None:
    if flag:
        raise RuntimeError(f"{function} returned {FLAG_NAMES.get(flag, flag)}")
