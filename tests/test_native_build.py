"""The workbench's own C (cosim.native_build): compiled once into the cache and reused, rebuilt
after an edit, a compile error named with its file, and without a compiler the runs take the
Python loop and say why (run.json ``loop``) instead of failing."""
from __future__ import annotations

import ctypes
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.errors import CosimError
from cosim.native_build import built, library

ROOT = Path(__file__).resolve().parents[1]


def test_a_library_is_compiled_once_and_rebuilt_after_an_edit(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path / "cache"))
    source = tmp_path / "twice.c"
    source.write_text("double twice(double x) { return 2.0 * x; }\n")
    first = built(source)
    stamp = first.stat().st_mtime_ns
    assert built(source) == first and first.stat().st_mtime_ns == stamp   # reused, untouched
    twice = library(source).twice
    twice.argtypes, twice.restype = [ctypes.c_double], ctypes.c_double
    assert twice(1.25) == 2.5
    source.write_text("double twice(double x) { return x + x; }\n")
    second = built(source)
    assert second != first and second.is_file() and first.is_file()
    assert [p.name for p in (tmp_path / "cache").iterdir() if p.name.startswith(".")] == []


def test_a_compile_error_names_the_file_and_gives_the_compilers_message(tmp_path, monkeypatch):
    monkeypatch.setenv("COSIM_CACHE_DIR", str(tmp_path / "cache"))
    source = tmp_path / "broken.c"
    source.write_text("int broken(void) { return undefined_name; }\n")
    with pytest.raises(CosimError) as error:
        built(source)
    assert str(source) in str(error.value) and "undefined_name" in str(error.value)
    assert list((tmp_path / "cache").glob("broken-*.so")) == []


def test_without_a_compiler_a_run_takes_the_python_loop_and_says_why(tmp_path):
    """The plants are built (cached) first; then a fresh interpreter whose ``CC`` names no
    compiler runs the liftoff: the compiled loop cannot be had, the run still completes."""
    from cosim.fmu_build import build_fmu
    build_fmu("amb3dof")
    env = dict(os.environ, CC="no-such-compiler-cc", COSIM_LOOP="")
    code = ("import sys; from cosim.scenario import run_scenario; "
            "r = run_scenario('scenarios/amb_liftoff_pid.toml', {'experiment.stop_time': '0.01 s'}, "
            "out_dir=sys.argv[1], report=False); print(r.ok)")
    done = subprocess.run([sys.executable, "-c", code, str(tmp_path / "run")], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.split()[-1] == "True", done.stderr[-2000:]
    loop = json.loads((tmp_path / "run" / "run.json").read_text())["loop"]
    assert loop.startswith("python (compiled loop unavailable (CosimError: C compiler "
                           "'no-such-compiler-cc' not found"), loop
