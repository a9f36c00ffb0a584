"""The workbench's own C (the compiled time loop, the controllers' kernels): compiled once into
shared libraries, cached beside the built FMUs, and loaded with ctypes.

A library is keyed by a hash of its source, the compiler and the flags, so an edit always
rebuilds and no edit never does; the first process on a machine compiles it (about 0.1-0.3 s),
every later one loads it (about 1 ms). The same compiler as the plants' (``$CC`` or gcc).

Floating point: compiled without fused multiply-adds or reassociation (``-ffp-contract=off``;
no ``-ffast-math``, no ``-march``) and on x86-64's SSE2 doubles, every operation is the IEEE
one Python does, in the order the source says: the compiled steps equal the Python loop's bit
for bit (``tests/test_compiled_loop.py``).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

from cosim.errors import CosimError

#: Compile flags; part of each library's key.
FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-Wall",
         "-Wextra")

_loaded: dict[Path, ctypes.CDLL] = {}


def library(source: str | os.PathLike) -> ctypes.CDLL:
    """The shared library compiled from the C file ``source``, loaded (once per process).

    Raises
    ------
    CosimError
        No C compiler, or the source does not compile (with the compiler's message).
    """
    source = Path(source)
    lib = _loaded.get(source)
    if lib is None:
        lib = _loaded[source] = ctypes.CDLL(str(built(source)))
    return lib


def built(source: Path) -> Path:
    """The cached shared library of ``source``, compiled first if there is none."""
    from cosim.fmu_build import _compiler, cache_dir

    compiler = _compiler()
    digest = hashlib.sha256("\0".join((compiler, *FLAGS)).encode() + b"\0" +
                            source.read_bytes()).hexdigest()
    cache = cache_dir()
    target = cache / f"{source.stem}-{digest[:20]}.so"
    if target.is_file():
        return target
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f".build-{source.stem}-", dir=cache) as tmp:
        out = Path(tmp) / target.name
        done = subprocess.run([compiler, *FLAGS, "-o", str(out), str(source), "-lm"],
                              capture_output=True, text=True)
        if done.returncode != 0:
            raise CosimError(f"compiling {source} failed:\n{done.stderr.strip()}")
        # Atomic publish: a concurrent builder of the same key writes identical bytes.
        os.replace(out, target)
    return target
