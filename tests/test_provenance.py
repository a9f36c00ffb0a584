"""What a result records about how it was made: reproducible FMU archives, the source revision
and the run facts declared by the scenario (cosim.fmu_build, cosim.provenance, cosim.run_facts).

A recorded FMU sha256 is only worth keeping if the same sources give the same bytes again (a
resumed batch compares hashes; a colleague rebuilds to check one); the facts are what the report
groups and compares runs by, so they must come from the scenario, not from its name.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from cosim.errors import ConfigurationError
from cosim.provenance import source_revision
from cosim.run_facts import resolve_facts, run_facts
from cosim.scenario import load_data, load_scenario, run_resolved

ROOT = Path(__file__).resolve().parents[1]
OSCILLATOR = ROOT / "tests" / "fixtures" / "oscillator.toml"


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.slow
def test_fmu_build_force_gives_the_same_sha256(tmp_path):
    """Two forced builds of the same sources by the CLI, a second apart (zip timestamps have
    2 s resolution, so the second build also starts in another 2 s slot in most runs), in two
    cache folders: identical bytes, entries in sorted order with the fixed 1980 timestamp."""
    shas, names = [], []
    for k in range(2):
        env = dict(os.environ, COSIM_CACHE_DIR=str(tmp_path / f"cache{k}"))
        done = subprocess.run([sys.executable, "-m", "cosim.cli", "fmu", "build",
                               "hybrid_maglev", "--force"], capture_output=True, text=True,
                              env=env, timeout=300)
        assert done.returncode == 0, done.stderr
        path = Path(done.stdout.strip())
        shas.append(_sha(path))
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
        names.append([i.filename for i in infos])
        assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
        assert oct(path.stat().st_mode & 0o777) == oct(0o644 & ~_umask())
        if k == 0:
            import time
            time.sleep(2.1)
    assert shas[0] == shas[1]
    assert names[0] == sorted(names[0]) == names[1]
    assert "modelDescription.xml" in names[0]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def test_source_revision_is_the_checkout_commit():
    rev = source_revision()
    git = shutil.which("git")
    assert git, "git is needed to check the recorded revision"
    head = subprocess.run([git, "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True,
                          text=True)
    if head.returncode == 0:
        assert rev["commit"] == head.stdout.strip() and isinstance(rev["dirty"], bool)
    else:
        assert rev["commit"] == "unknown" and rev["reason"]


def test_source_revision_outside_a_checkout_says_unknown_and_why(tmp_path):
    """A copy of the package outside any git repository (as an installed wheel would be)."""
    pkg = tmp_path / "copy" / "cosim"
    pkg.mkdir(parents=True)
    shutil.copy(ROOT / "cosim" / "provenance.py", pkg / "provenance.py")
    code = ("import importlib.util, json, sys; "
            f"s = importlib.util.spec_from_file_location('p', {str(pkg / 'provenance.py')!r}); "
            "m = importlib.util.module_from_spec(s); s.loader.exec_module(m); "
            "print(json.dumps(m.source_revision()))")
    env = dict(os.environ, GIT_CEILING_DIRECTORIES=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         cwd=tmp_path)
    rev = json.loads(out.stdout)
    assert rev["commit"] == "unknown" and "not a git checkout" in rev["reason"]


def test_run_json_holds_the_declared_facts_and_the_revision(tmp_path):
    raw = _oscillator_raw()
    raw["facts"] = {"experiment": "liftoff", "controller": "PD", "gains": "by hand"}
    sc = load_data(raw, path=OSCILLATOR, overrides={"controller.kp": "80"})
    run_resolved(sc.resolved, tmp_path / "run", overrides=sc.overrides)
    run = json.loads((tmp_path / "run" / "run.json").read_text())
    assert run["facts"] == {"experiment": "liftoff", "controller": "PD",
                            "gains": "by hand; kp = 80 (override)", "calibrated": [],
                            "reading": "", "swapped": []}
    assert run["source_revision"] == source_revision()


def test_a_scenario_without_facts_is_other_whatever_its_name():
    """Named like a paper experiment, but with no [facts]: the report must not take it for one."""
    raw = _oscillator_raw()
    raw["name"] = "amb_liftoff_pid"
    facts = run_facts(load_data(raw, path=OSCILLATOR).resolved)
    assert facts["experiment"] == "other" and facts["controller"] == ""


def test_swapped_slaves_are_facts():
    sc = load_data(_oscillator_raw(), path=OSCILLATOR,
                   overrides={"slaves.controller.python": "tests.fixtures.toy:PD"})
    assert run_facts(sc.resolved, sc.overrides)["swapped"] == ["controller"]


@pytest.mark.parametrize("facts, message", [
    ({"experiment": "lift-off"}, "experiment = 'lift-off': expected one of liftoff"),
    ({"controler": "PID"}, "controler"),
    ({"calibrated": "x"}, "calibrated must be a list"),
    ({"gains": 3}, "gains must be text"),
])
def test_bad_facts_name_the_file_and_key(facts, message):
    with pytest.raises(ConfigurationError, match="oscillator.toml") as info:
        resolve_facts(facts, str(OSCILLATOR))
    assert message in str(info.value)


def test_every_paper_scenario_declares_its_experiment():
    for path in sorted((ROOT / "scenarios").glob("*.toml")):
        facts = load_scenario(path).resolved["facts"]
        assert facts["experiment"] in ("liftoff", "speed", "stiffness", "track",
                                       "sensitivity"), path.name
        assert facts["controller"] and facts["gains"], path.name


def _oscillator_raw() -> dict:
    from cosim.toml_compat import tomllib
    return tomllib.loads(OSCILLATOR.read_text())


def test_the_recorded_versions_are_the_installed_packages_versions():
    """run.json ``versions``: read from the imported packages' ``__version__`` where they have
    one (cheaper than the metadata), which must say what the installed metadata says; the
    same in a fresh interpreter that imported none of them (the metadata then)."""
    import importlib.metadata as im

    import fmpy
    import numpy
    import pandas
    import pyarrow

    from cosim import results
    expected = {p: im.version(p) for p in ("fmpy", "numpy", "scipy", "pandas", "pyarrow")}
    assert [m.__version__ for m in (fmpy, numpy, pandas, pyarrow)] == [
        expected[p] for p in ("fmpy", "numpy", "pandas", "pyarrow")]
    results._VERSIONS.clear()
    here = results.versions()
    fresh = json.loads(subprocess.run(
        [sys.executable, "-c", "import json; from cosim.results import versions; "
         "print(json.dumps(versions()))"], cwd=ROOT, capture_output=True, text=True,
        check=True).stdout)
    assert {p: here[p] for p in expected} == expected == {p: fresh[p] for p in expected}
    import cosim
    assert here["cosim"] == fresh["cosim"] == cosim.__version__
