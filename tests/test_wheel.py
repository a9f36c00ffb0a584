"""cosim installed from its wheel, used outside the checkout (docs/design.md section 13).

The wheel is built from a copy of the working tree, installed with pip into a fresh virtual
environment, and used from an empty folder with an empty FMU cache, so the plants are compiled
from the sources inside the wheel. The environment reuses the machine's site packages for the
dependencies (pip still resolves them against the wheel's requirements), and the test checks
that the cosim it runs is the installed one, not this checkout.
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pandas as pd
import pytest

import cosim
from cosim.toml_compat import tomllib

ROOT = Path(__file__).resolve().parents[1]
_NOT_SOURCES = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__",
                                      ".hypothesis", ".pytest_cache", "reports", "*.fmu", "*.so")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv python, environment without this checkout) with the wheel installed."""
    base = tmp_path_factory.mktemp("wheel")
    src = base / "src"
    shutil.copytree(ROOT, src, ignore=_NOT_SOURCES)
    run = _runner(os.environ)
    run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(base / "dist"),
         str(src)])
    (wheel,) = (base / "dist").glob("cosim-*.whl")
    venv = base / "venv"
    run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)])
    env = {k: v for k, v in os.environ.items() if k not in {"PYTHONPATH", "COSIM_FMU_SOURCES"}}
    env["PATH"] = f"{venv / 'bin'}{os.pathsep}{env['PATH']}"
    env["COSIM_CACHE_DIR"] = str(base / "fmu-cache")  # empty: plants build from the wheel
    run = _runner(env)
    run([str(venv / "bin" / "python"), "-m", "pip", "install", "-q", str(wheel)], cwd=base)
    return wheel, venv / "bin" / "python", env


def _runner(env):
    def run(cmd, cwd=None):
        done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{cmd}\n{done.stdout}\n{done.stderr}"
        return done.stdout
    return run


@pytest.mark.slow
def test_wheel_carries_the_plant_sources_and_examples(installed):
    wheel, _, _ = installed
    names = set(zipfile.ZipFile(wheel).namelist())
    for plant in ("amb3dof", "hybrid_maglev"):
        assert f"cosim/_fmus/{plant}/model.c" in names and f"cosim/_fmus/{plant}/config.h" in names
    for p in sorted((ROOT / "fmus").rglob("*")):
        if p.is_file() and p.suffix in {".c", ".h"}:
            assert f"cosim/_fmus/{p.relative_to(ROOT / 'fmus')}" in names, p
    for p in cosim.list_examples():
        assert f"cosim/_examples/{p.name}" in names, p.name
    for p in sorted((ROOT / "cosim").rglob("*.c")):   # the compiled loop's and kernels' C
        assert f"{p.relative_to(ROOT)}" in names, p
    metadata = zipfile.ZipFile(wheel).read(
        next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    requires = [line for line in metadata.splitlines() if line.startswith("Requires-Dist:")]
    core = [r for r in requires if "extra ==" not in r]
    assert not any("dask" in r or "pythonfmu" in r for r in core), core
    assert any("dask" in r and 'extra == "dask"' in r for r in requires)


@pytest.mark.slow
def test_installed_cosim_runs_a_scenario_and_a_batch_from_an_empty_folder(installed, tmp_path):
    """The issue's "done when": cosim examples --copy ex && cosim run ex/amb_liftoff_pid.toml;
    cosim.run(...).to_pandas() writing nothing; a two-row batch; cosim --version."""
    _, python, env = installed
    run = _runner(env)
    venv = python.parent.parent
    where = run([str(python), "-c", "import cosim, cosim.fmu_build as b; "
                 "print(cosim.__file__); print(b.source_root())"], cwd=tmp_path).split()
    assert all(Path(p).is_relative_to(venv) for p in where), where

    folder = tmp_path / "user"
    folder.mkdir()
    assert run(["cosim", "--version"], cwd=folder).strip() == f"cosim {cosim.__version__}"
    run(["cosim", "examples", "--copy", "ex"], cwd=folder)
    out = run(["cosim", "run", "ex/amb_liftoff_pid.toml", "--out", "liftoff"], cwd=folder)
    assert out.startswith("amb_liftoff_pid: ok")
    assert (folder / "liftoff" / "run.json").is_file()
    assert (folder / "liftoff" / "index.html").is_file()
    # The compiled loop built from the wheel's C, not the Python loop for want of it.
    assert json.loads((folder / "liftoff" / "run.json").read_text())["loop"] == "compiled"
    fmus = list(Path(env["COSIM_CACHE_DIR"]).glob("amb3dof-*.fmu"))
    assert len(fmus) == 1, "the plant was not built from the wheel's sources"

    before = sorted(p.relative_to(folder) for p in folder.rglob("*"))
    shape = run([str(python), "-c", "import cosim; "
                 "print(cosim.run('ex/amb_liftoff_pid.toml').to_pandas().shape)"], cwd=folder)
    recorded = tomllib.loads((folder / "ex" / "amb_liftoff_pid.toml").read_text())["record"]
    # 0.3 s at 0.1 ms plus t = 0; time and the scenario's recorded variables
    assert shape.strip() == f"(3001, {1 + len(recorded['variables'])})"
    assert sorted(p.relative_to(folder) for p in folder.rglob("*")) == before

    batch = folder / "two.csv"
    with open(batch, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run_id", "scenario", "controller.kp_x", "experiment.stop_time"])
        w.writerow(["kp_16k", "ex/amb_liftoff_pid.toml", "16000", "0.1 s"])
        w.writerow(["kp_20k", "ex/amb_liftoff_pid.toml", "20000", "0.1 s"])
    run(["cosim", "batch", "two.csv", "--out", "sweep", "--workers", "2"], cwd=folder)
    summary = pd.read_csv(folder / "sweep" / "summary.csv")
    assert list(summary["run_id"]) == ["kp_16k", "kp_20k"]
    assert list(summary["status"]) == ["ok", "ok"]
    assert (folder / "sweep" / "index.html").is_file()
