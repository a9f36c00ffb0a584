"""Make the repository importable in every process the tests start (row processes of
``cosim batch``, Dask workers, ``python -m cosim ...`` subprocesses), so that scenarios can name
test slaves such as ``tests.fixtures.toy:Oscillator``; and the paper batch shared by the tests
that read it; the scenario hash as first written, the reference of the code that replaced
it."""
import hashlib
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

ROOT = str(Path(__file__).resolve().parent.parent)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
_paths = os.environ.get("PYTHONPATH", "").split(os.pathsep)
if ROOT not in _paths:
    os.environ["PYTHONPATH"] = os.pathsep.join([ROOT] + [p for p in _paths if p])


@pytest.fixture(scope="session")
def paper_batch(tmp_path_factory):
    """The README's main job, run once per session and shared by the tests that read it:
    ``cosim batch scenarios/paper.csv`` with 2 workers into a fresh folder, under the usual
    umask 022 (the file-mode checks expect 0644/0755). Returns ``(folder, completed process)``;
    the tests assert on the return code themselves."""
    out = tmp_path_factory.mktemp("paper_batch") / "paper"
    old = os.umask(0o022)
    try:
        done = subprocess.run([sys.executable, "-m", "cosim.cli", "batch",
                               str(Path(ROOT) / "scenarios" / "paper.csv"), "--out", str(out),
                               "--workers", "2"], capture_output=True, text=True, timeout=900)
    finally:
        os.umask(old)
    return out, done


def _fmu_paths_as_first_written(resolved) -> list[str]:
    """Every existing .fmu file a resolved scenario names, by the recursive walk first
    written, every string lowered."""
    found = []

    def walk(obj):
        if isinstance(obj, dict):
            for v in obj.values():
                walk(v)
        elif isinstance(obj, list):
            for v in obj:
                walk(v)
        elif isinstance(obj, str) and obj.lower().endswith(".fmu") and os.path.isfile(obj):
            found.append(obj)
    walk(resolved)
    return sorted(set(found))


def _hash_as_first_written(resolved) -> str:
    """sha256 of the canonical JSON of the scenario, its FMUs' and its Python slave modules'
    plain sha256 read from the files themselves (the FMUs by the recursive walk)."""
    from cosim.results import canonical_json, python_sources

    def plain(path):
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()

    return hashlib.sha256(canonical_json({
        "scenario": resolved,
        "fmus": {p: plain(p) for p in _fmu_paths_as_first_written(resolved)},
        "python": {t: plain(p) for t, p in python_sources(resolved).items()}})
        .encode()).hexdigest()


@pytest.fixture
def first_written():
    """The scenario hash as first written (``fmu_paths``, ``hash``): the reference the faster
    walk and the shared digests of ``cosim.results.hash_resolved`` must equal, since a resumed
    batch finds its finished rows by that hash."""
    return SimpleNamespace(fmu_paths=_fmu_paths_as_first_written, hash=_hash_as_first_written)
