"""The compiled base steps of the time loop (``native_loop.c`` beside this module, compiled
once per machine by :mod:`cosim.native_build`): what :mod:`cosim.master.compiled` runs between
the points where the Python loop must act.

``run_segment(ka, kb, t0, h, segment)`` does, for base steps ``ka <= k < kb`` from tick ``t0``
with ``h`` ticks per step, exactly what the Python loop of
:class:`cosim.master.execution.Execution` does between events (the C file says how), on the
master's preallocated buffers, which ``segment`` (a :class:`Segment`) points at. Where the
Python loop would raise, the segment stops and says why in ``report`` (the step, what failed,
the stage, the call, the FMI status); :mod:`cosim.master.compiled` raises the same error from
there.

The stage table ``stages`` has one row per slave in stepping order, columns ``ST_*``.
Importing this module loads the library, compiling it first on a new machine; it raises
:class:`~cosim.errors.CosimError` without a C compiler.
"""
from __future__ import annotations

import ctypes
from pathlib import Path

from cosim.errors import CosimError
from cosim.native_build import library

#: Columns of the stage table (int64); the C file's enum.
ST_KIND, ST_DEC, ST_A, ST_B, ST_IN_OFF, ST_IN_LEN, ST_GATHER, ST_SCALED, ST_COMPONENT, \
    ST_GET, ST_SET, ST_STEP, ST_VALUES, ST_STATE, ST_PROGRESS = range(15)
ST_COLUMNS = 15
#: ``ST_KIND``: an FMI 2.0 Co-Simulation FMU, or a Python slave's compiled kernel.
KIND_FMU, KIND_KERNEL = 0, 1
#: ``report[1]``: the segment ran to ``kb``; an FMI call returned an error status; a kernel
#: returned non-zero; a value on the bus is not finite after the step; a ramp's setReal failed.
DONE, FMI_ERROR, KERNEL_ERROR, NOT_FINITE, RAMP_ERROR = range(5)
#: ``report[3]`` for FMI_ERROR: which call.
CALL_SET, CALL_STEP, CALL_GET = range(3)

_P, _N = ctypes.c_void_p, ctypes.c_int64


class Segment(ctypes.Structure):
    """What a segment reads and writes: the addresses of the compiled loop's arrays and their
    lengths (the C struct ``Segment``; the C file documents each field)."""

    _fields_ = [("jacobi", _N), ("bus", _P), ("n_bus", _N), ("stages", _P), ("n_stages", _N),
                ("stage_h", _P), ("src", _P), ("scale", _P), ("in_vr", _P), ("in_idx", _P),
                ("inbuf", _P), ("out_vr", _P), ("out_idx", _P), ("out_off", _P),
                ("progress", _P), ("ramp_int", _P), ("n_ramps", _N), ("ramp_real", _P),
                ("ramp_vr", _P), ("ramp_value", _P), ("rec_int", _P), ("n_rec", _N),
                ("rec_slots", _P), ("rec_rows", _P), ("records", _P), ("rec_stride", _P),
                ("marks", _P), ("report", _P)]


_LIB = library(Path(__file__).with_suffix(".c"))
if _N.in_dll(_LIB, "segment_size").value != ctypes.sizeof(Segment) or \
        _N.in_dll(_LIB, "stage_columns").value != ST_COLUMNS:
    raise CosimError(f"{Path(__file__).with_suffix('.c')} and {__file__} describe the segment "
                     "differently (its struct or the stage table's columns)")
run_segment = _LIB.run_segment
run_segment.argtypes = [_N, _N, _N, _N, ctypes.POINTER(Segment)]
run_segment.restype = None
