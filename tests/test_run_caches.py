"""What a run keeps between runs so that its set-up and finish cost little (issue 10, end to
end): the FMU's extraction shared per file content, its modelDescription kept parsed, the
VSSVS controller's R of eq (29) solved once per exact input. Each must be right under change
(a rebuilt FMU, an edited parameter) and under concurrency (two processes, a batch on 2
workers), and a run with warm caches must equal a run with cold caches exactly.

No clock is asserted."""
from __future__ import annotations

import csv
import json
import multiprocessing
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import fmu_archive
from cosim.design import vssvs as design
from tests.bad_inputs import archives

ROOT = Path(__file__).resolve().parent.parent
LIFTOFF = ROOT / "scenarios" / "amb_liftoff_vssvs.toml"


from cosim.controllers import vssvs as controller  # noqa: E402

_MEMOS = (fmu_archive._DIGESTS, fmu_archive._IN_USE, fmu_archive._DESCRIPTIONS,
          fmu_archive._CHECKED, design._R_SOLVED, controller._LAWS)


@pytest.fixture
def caches(tmp_path, monkeypatch):
    """Empty extraction and design caches and in-process memos for the test (the memos are
    restored after it)."""
    monkeypatch.setenv("COSIM_EXTRACT_DIR", str(tmp_path / "extract"))
    monkeypatch.setenv("COSIM_DESIGN_CACHE_DIR", str(tmp_path / "design"))
    saved = [m.copy() for m in _MEMOS]
    for m in _MEMOS:
        m.clear()
    yield tmp_path
    for m, old in zip(_MEMOS, saved):
        m.clear()
        m.update(old)


def _fmu(path: Path, text: str = "r") -> Path:
    return archives.plain(path, {"modelDescription.xml": archives.model_description(),
                                 "resources/r.txt": text, "binaries/linux64/m.so": b"\0" * 64})


# --- the shared extraction ---------------------------------------------------------------------

def test_one_extraction_per_file_content_and_a_rebuilt_fmu_gets_its_own(caches):
    fmu = _fmu(caches / "m.fmu")
    first, shared = fmu_archive.shared_extraction(fmu)
    assert shared and Path(first).name == f"sha256-{fmu_archive.file_digest(fmu)}"
    assert (Path(first) / "resources" / "r.txt").read_text() == "r"
    fmu_archive.release_extraction(first)
    again, _ = fmu_archive.shared_extraction(fmu)
    assert again == first
    fmu_archive.release_extraction(again)
    # Rebuilt in place (same path, new content): another digest, another folder, new content.
    os.remove(fmu)
    _fmu(fmu, "rebuilt")
    rebuilt, shared = fmu_archive.shared_extraction(fmu)
    assert shared and rebuilt != first
    assert (Path(rebuilt) / "resources" / "r.txt").read_text() == "rebuilt"
    assert (Path(first) / "resources" / "r.txt").read_text() == "r", "the old one is untouched"
    fmu_archive.release_extraction(rebuilt)


def test_a_second_live_instance_and_an_incomplete_folder_get_a_private_copy(caches):
    fmu = _fmu(caches / "m.fmu")
    held, shared = fmu_archive.shared_extraction(fmu)
    assert shared
    # Two live instances in one process never share one loaded library (and its globals).
    private, shared2 = fmu_archive.shared_extraction(fmu)
    assert not shared2 and private != held
    assert Path(private).name.startswith(f"{os.getpid()}-")
    fmu_archive.release_extraction(held)
    # A file of the shared folder removed (a temp cleaner): the folder is not used.
    os.remove(Path(held) / "resources" / "r.txt")
    fallback, shared3 = fmu_archive.shared_extraction(fmu)
    assert not shared3 and (Path(fallback) / "resources" / "r.txt").read_text() == "r"


def _extract_in_child(fmu: str, extract_dir: str, start, out) -> None:
    os.environ["COSIM_EXTRACT_DIR"] = extract_dir
    start.wait()
    folder, shared = fmu_archive.shared_extraction(fmu)
    files = sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*") if p.is_file())
    out.put((folder, shared, files))


def test_processes_extracting_at_once_all_use_one_complete_folder(caches):
    """Four processes released at once on an FMU nobody has extracted: whoever wins the
    rename, every process ends up with the same, complete folder and no staging folder is
    left behind."""
    fmu = archives.plain(caches / "big.fmu", {
        "modelDescription.xml": archives.model_description(),
        **{f"resources/part{i}.bin": os.urandom(200_000) for i in range(8)}})
    ctx = multiprocessing.get_context("fork")
    start, out = ctx.Barrier(4), ctx.Queue()
    procs = [ctx.Process(target=_extract_in_child,
                         args=(str(fmu), os.environ["COSIM_EXTRACT_DIR"], start, out))
             for _ in range(4)]
    for p in procs:
        p.start()
    got = [out.get(timeout=60) for _ in procs]
    for p in procs:
        p.join(60)
        assert p.exitcode == 0
    with zipfile.ZipFile(fmu) as z:
        expected = sorted(i.filename for i in z.infolist()) + [".cosim-manifest.json"]
    assert {g[0] for g in got} == {got[0][0]} and all(g[1] for g in got)
    assert all(g[2] == sorted(expected) for g in got)
    left = sorted(p.name for p in Path(os.environ["COSIM_EXTRACT_DIR"]).iterdir() if p.is_dir())
    assert left == [Path(got[0][0]).name]


def test_a_staging_folder_of_a_dead_process_is_never_used_and_is_swept(caches):
    fmu = _fmu(caches / "m.fmu")
    root = fmu_archive.extraction_root()
    dead = os.fork()
    if dead == 0:
        os._exit(0)
    os.waitpid(dead, 0)
    half = root / f"{dead}-staging"    # what a killed extraction leaves: never renamed
    (half / "resources").mkdir(parents=True)
    folder, shared = fmu_archive.shared_extraction(fmu)
    assert shared and Path(folder) != half and (Path(folder) / "resources" / "r.txt").is_file()
    fmu_archive.release_extraction(folder)
    assert half in fmu_archive.remove_stale_extractions()
    assert Path(folder).is_dir(), "a shared folder in use recently stays"
    # Unused for longer than SHARED_KEEP_DAYS: removed.
    old = os.stat(folder).st_mtime - (fmu_archive.SHARED_KEEP_DAYS + 1) * 86400
    os.utime(folder, (old, old))
    assert Path(folder) in fmu_archive.remove_stale_extractions()
    assert not Path(folder).exists()


# --- the kept modelDescription -------------------------------------------------------------------

def test_a_kept_description_is_the_parsed_one_and_follows_a_rebuilt_fmu(caches):
    from fmpy import read_model_description as fmpy_read

    fmu = _fmu(caches / "m.fmu")
    first = fmu_archive.read_model_description(fmu)
    kept = list(fmu_archive.extraction_root().glob("sha256-*.pickle"))
    assert len(kept) == 1
    fmu_archive._DESCRIPTIONS.clear()       # as a new process: the pickle serves
    loaded = fmu_archive.read_model_description(fmu)
    assert loaded is not first and loaded.guid == first.guid == fmpy_read(str(fmu)).guid
    assert [v.name for v in loaded.modelVariables] == [v.name for v in first.modelVariables]
    # A rebuilt FMU with another GUID: another digest, read afresh.
    os.remove(fmu)
    archives.plain(fmu, {"modelDescription.xml": archives.model_description(3).replace(
        "{g}", "{rebuilt}"), "binaries/linux64/m.so": b"\0"})
    rebuilt = fmu_archive.read_model_description(fmu)
    assert rebuilt.guid == "{rebuilt}" and len(rebuilt.modelVariables) == 3
    # A damaged pickle is not used: the XML is read again.
    for p in fmu_archive.extraction_root().glob("sha256-*.pickle"):
        p.write_bytes(b"not a pickle")
    fmu_archive._DESCRIPTIONS.clear()
    assert fmu_archive.read_model_description(fmu).guid == "{rebuilt}"


# --- R of eq (29) --------------------------------------------------------------------------------

AXIS = dict(k_s=250e3, k_i=42.0, m=1.0, k1=np.array([6974.9, 15.79]))


def _fresh_r(k_s, k_i, m, k1):
    from cosim.design.linearize import AxisModel
    a, b = AxisModel(k_s, k_i, m).paper_state_space("SI")
    d = design.design_vssvs(a, b, k1, np.zeros(2), design.paper_q0_si())
    return d.R, d.checks["step 1: A - B k1' is Hurwitz"]


def test_a_cached_r_is_the_solved_r_bit_for_bit(caches):
    solved, ok = design.controller_r(**AXIS)            # miss: solved and written
    fresh, fresh_ok = _fresh_r(**AXIS)
    assert ok and fresh_ok and solved.tobytes() == fresh.tobytes()
    design._R_SOLVED.clear()                            # as a new process: read from disk
    files = list(Path(os.environ["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-r-*.json"))
    assert len(files) == 1
    read, _ = design.controller_r(**AXIS)
    assert read.tobytes() == fresh.tobytes()
    # The same file doctored: an R that is not the solve would be caught by the comparison
    # above; a file recording other inputs is not used at all.
    data = json.loads(files[0].read_text())
    data["inputs"][0] = float(1.0).hex()
    data["R"] = [float(9.0).hex()] * 4
    files[0].write_text(json.dumps(data))
    design._R_SOLVED.clear()
    assert design.controller_r(**AXIS)[0].tobytes() == fresh.tobytes()


@pytest.mark.parametrize("change", ["k_s", "k_i", "m", "k1p", "k1d"])
def test_a_change_of_any_input_of_r_misses_the_cache(caches, change):
    design.controller_r(**AXIS)
    changed = dict(AXIS, k1=AXIS["k1"].copy())
    if change in ("k1p", "k1d"):
        n = 0 if change == "k1p" else 1
        changed["k1"][n] = np.nextafter(changed["k1"][n], np.inf)   # one ulp
    else:
        changed[change] = np.nextafter(changed[change], np.inf)
    got, _ = design.controller_r(**changed)
    fresh, _ = _fresh_r(**changed)
    assert got.tobytes() == fresh.tobytes()
    assert len(list(Path(os.environ["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-r-*.json"))) == 2


def test_a_non_stabilising_k1_is_refused_from_the_cache_too(caches):
    from cosim.controllers.vssvs import VSSVS
    from cosim.errors import ConfigurationError

    for _ in range(2):   # solved the first time; the second, the kept "not Hurwitz" answers
        design._R_SOLVED.clear()
        c = VSSVS()
        c.name = "controller"
        with pytest.raises(ConfigurationError, match="does not stabilise"):
            c.instantiate(0.0, {"k1p_x": 1000.0})
    # The x axis is refused before y and z are designed: one entry, the refused one.
    assert len(list(Path(os.environ["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-r-*.json"))) == 1


def test_a_law_loaded_from_disk_is_the_compiled_one(caches):
    c = controller.VSSVS()
    c.name = "controller"
    c.instantiate(0.0, {})
    assert not controller._LAWS          # built at the first step in Python, not before
    c.step(0.0, 1e-4)
    source = next(iter(controller._LAWS))
    files = list(Path(os.environ["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-law-*.marshal"))
    assert len(files) == 1
    controller._LAWS.clear()                       # as a new process
    loaded = controller._compiled(source)
    assert loaded == compile(source, "<VSSVS law>", "exec")
    # Another law (one gain changed): another entry, compiled from its own source.
    c.instantiate(0.0, {"k2p_x": controller.DEFAULTS["x"]["k2p"] * 1.01})
    c.step(0.0, 1e-4)
    assert len(list(Path(os.environ["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-law-*"))) == 2
    # A damaged entry is compiled again.
    files[0].write_bytes(b"\x00garbage")
    controller._LAWS.clear()
    assert controller._compiled(source) == compile(source, "<VSSVS law>", "exec")


# --- whole runs: warm equals cold, concurrent rows ----------------------------------------------

_RUN = """
import json, sys
from cosim.scenario import load_scenario, run_resolved
res = run_resolved(load_scenario(sys.argv[1], {"experiment.stop_time": "30 ms"}).resolved, None)
df = res.df
print(json.dumps({"ok": res.ok, "columns": list(df.columns),
                  "values": df.to_numpy(dtype=float).tobytes().hex(),
                  "metrics": {k: (None if v is None else float(v).hex())
                              for k, v in res.metrics.items()}}))
"""


def _run_in_new_process(env: dict) -> dict:
    done = subprocess.run([sys.executable, "-c", _RUN, str(LIFTOFF)], env=env, cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_run_with_warm_caches_equals_a_run_with_cold_caches_exactly(caches):
    env = dict(os.environ)
    cold = _run_in_new_process(env)        # empty caches: extracts, parses, solves, writes
    assert cold["ok"]
    assert list(fmu_archive.extraction_root().glob("sha256-*"))
    assert list(Path(env["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-r-*.json"))
    warm = _run_in_new_process(env)        # everything from the caches
    assert warm == cold


def test_a_batch_on_two_workers_with_cold_caches_equals_one_run(caches):
    from cosim.batch import run_batch
    from cosim.scenario import load_scenario, run_resolved

    path = caches / "rows.csv"
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["run_id", "scenario", "experiment.stop_time", "controller.k_s_x"])
        for i in range(4):   # two rows share each design input; all share the FMU
            w.writerow([f"r{i}", str(LIFTOFF), "20 ms", "250000" if i % 2 else "260000"])
    result = run_batch(path, out_dir=caches / "out", workers=2, report=False)
    assert result.count("ok") == 4
    from cosim.results import read_run
    for i in range(4):
        row = read_run(caches / "out" / f"r{i}")
        assert row.run["status"] == "ok", row.run["error"]
        ref = run_resolved(load_scenario(LIFTOFF, {
            "experiment.stop_time": "20 ms",
            "slaves.controller.parameters.k_s_x": 250000.0 if i % 2 else 260000.0}).resolved,
            None)
        assert np.array_equal(row.df[ref.df.columns].to_numpy(dtype=float),
                              ref.df.to_numpy(dtype=float))
    # Three design inputs in all: x at 260 kN/m, x at 250 kN/m (the very input of y, which
    # shares it), z.
    assert len(list(Path(os.environ["COSIM_DESIGN_CACHE_DIR"]).glob("vssvs-r-*.json"))) == 3
    assert len([p for p in fmu_archive.extraction_root().glob("sha256-*") if p.is_dir()]) == 1


# --- FMI functions bound on first call ----------------------------------------------------------

@pytest.mark.parametrize("fmi", ["2", "3"])
def test_functions_bound_on_first_call_have_fmpy_s_own_prototypes(fmi, tmp_path):
    """Every FMI function fmpy binds at load gets, when first called through the lazy class,
    the same argument names, argtypes and restype (amb3dof built for FMI 2.0 and 3.0)."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    from cosim import fmu_build
    from cosim.slaves.fmu_binding import lazy_class

    path = fmu_build.build_fmu("amb3dof", fmi_version=fmi)
    md = fmu_archive.read_model_description(path)
    cls = FMU2Slave if fmi == "2" else FMU3Slave
    unzip = extract(str(path), str(tmp_path / "x"))
    args = dict(guid=md.guid, unzipDirectory=unzip,
                modelIdentifier=md.coSimulation.modelIdentifier)
    eager, lazy = cls(**args), lazy_class(cls)(**args)
    assert isinstance(lazy, cls) and type(lazy).__name__ == cls.__name__
    assert len(eager._functions) > 30 and len(lazy._functions) == 0
    for name, f in eager._functions.items():
        g = lazy._functions[name]
        assert (g.argnames, g.argtypes, g.restype) == (f.argnames, f.argtypes, f.restype), name
    assert set(lazy._functions) == set(eager._functions)
    eager.freeLibrary()
    lazy.freeLibrary()


def test_a_prototype_read_from_the_function_is_the_one_inspect_reads():
    """The prototypes read from a method's code and annotations equal ``inspect.signature``'s
    for every FMI method of fmpy's four classes; a function they cannot describe (wrapped,
    keyword-only arguments, annotations as text) takes the signature instead."""
    import functools

    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    from cosim.slaves import fmu_binding

    seen = 0
    for cls in (FMU2Slave, FMU2Model, FMU3Slave, FMU3Model):
        for name in dir(cls):
            if name.startswith(("fmi2", "fmi3")) and callable(getattr(cls, name)):
                fn = getattr(cls, name)
                assert fmu_binding._plain_prototype(fn) == \
                    fmu_binding._signature_prototype(fn), f"{cls.__name__}.{name}"
                seen += 1
    assert seen > 150

    def plain(self, a, b): ...

    def keyword_only(self, a, *, b): ...

    def as_text(self, a: int) -> int: ...   # text: this file's annotations are postponed

    plain.__annotations__ = {"a": int, "b": bytes, "return": int}
    keyword_only.__annotations__ = {"a": int, "b": int, "return": int}

    @functools.wraps(plain)
    def wrapped(*args, **kwargs): ...

    assert fmu_binding._plain_prototype(plain) == (["a", "b"], [int, bytes], fmu_binding.c_int)
    for fn in (keyword_only, as_text, wrapped):
        assert fmu_binding._plain_prototype(fn) is None


def test_the_design_code_tag_is_the_source_that_runs_and_follows_an_edit(tmp_path, monkeypatch):
    """R's cache key carries the tag of the design module's source as imported; the same
    module with one more line gives another tag, so an edited design misses the cache."""
    assert design._CODE_TAG == design._code_tag()
    edited = tmp_path / "vssvs.py"
    edited.write_bytes(Path(design.__file__).read_bytes() + b"# one more line\n")
    monkeypatch.setattr(design, "__file__", str(edited))
    assert design._code_tag() != design._CODE_TAG


def test_an_archive_check_is_kept_per_content_and_limits(caches, monkeypatch):
    from cosim.errors import ConfigurationError

    fmu = _fmu(caches / "m.fmu")
    fmu_archive.check_archive(fmu)
    assert len(list(fmu_archive.extraction_root().glob("sha256-*.checked-*"))) == 1
    fmu_archive._CHECKED.clear()                     # as a new process: the marker answers
    calls = []
    real = fmu_archive.archive_problems
    monkeypatch.setattr(fmu_archive, "archive_problems",
                        lambda *a, **k: calls.append(a) or real(*a, **k))
    fmu_archive.check_archive(fmu)
    assert calls == []
    # Other limits: checked again, and refused under a limit the archive exceeds.
    monkeypatch.setenv("COSIM_FMU_MAX_ENTRIES", "2")
    with pytest.raises(ConfigurationError, match="COSIM_FMU_MAX_ENTRIES"):
        fmu_archive.check_archive(fmu)
    assert len(calls) == 1
    monkeypatch.delenv("COSIM_FMU_MAX_ENTRIES")
    # Another content at the same path (a zip bomb put in its place): checked, refused.
    os.remove(fmu)
    archives.ratio_bomb(fmu)
    with pytest.raises(ConfigurationError, match="zip bomb"):
        fmu_archive.check_archive(fmu)


def test_run_json_says_where_the_set_up_and_the_finish_go(tmp_path):
    from cosim.scenario import run_scenario

    res = run_scenario(LIFTOFF, {"experiment.stop_time": "10 ms"}, out_dir=tmp_path / "run",
                       report=False)
    t = res.run["timings"]
    assert set(t["setup_parts"]) == {"fmu_records", "build", "initialisation"}
    assert set(t["finish_parts"]) == {"tables", "metrics"}
    assert all(v >= 0.0 for v in [*t["setup_parts"].values(), *t["finish_parts"].values()])
    # Differences of one clock's readings: equal up to the rounding of a few subtractions.
    assert sum(t["setup_parts"].values()) == pytest.approx(t["setup"], rel=1e-9, abs=1e-12)
    assert sum(t["finish_parts"].values()) == pytest.approx(t["finish"], rel=1e-9, abs=1e-12)


def test_threads_of_one_process_never_share_one_live_extraction(caches):
    """Eight threads take the same FMU's extraction at once (a threaded Dask worker building
    slaves): exactly one gets the shared folder, the others private copies."""
    import threading

    fmu = _fmu(caches / "m.fmu")
    start, got = threading.Barrier(8), []

    def take():
        start.wait()
        got.append(fmu_archive.shared_extraction(fmu))
    threads = [threading.Thread(target=take) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert sum(shared for _, shared in got) == 1
    assert len({folder for folder, _ in got}) == 8


# --- the kept digest and the kept description's form ---------------------------------------------

def test_a_kept_digest_serves_a_new_process_and_follows_an_fmu_rebuilt_in_place(caches,
                                                                                monkeypatch):
    import hashlib

    fmu = _fmu(caches / "m.fmu", "first")
    fmu_archive.check_archive(fmu)        # passed: its digest is kept for the next process
    first = fmu_archive.file_digest(fmu)
    assert first == hashlib.sha256(fmu.read_bytes()).hexdigest()
    fmu_archive._DIGESTS.clear()          # as a new process: the kept digest answers, unread
    monkeypatch.setattr(fmu_archive, "open", lambda *a, **k: pytest.fail("hashed again"),
                        raising=False)
    assert fmu_archive.file_digest(fmu) == first
    monkeypatch.undo()
    # Rebuilt in place: same path, same size, its modification time set back.
    st = os.stat(fmu)
    rebuilt = _fmu(caches / "other.fmu", "other").read_bytes()
    assert len(rebuilt) == st.st_size
    with open(fmu, "r+b") as f:
        f.write(rebuilt)
    os.utime(fmu, ns=(st.st_atime_ns, st.st_mtime_ns))
    fmu_archive._DIGESTS.clear()
    assert fmu_archive.file_digest(fmu) == hashlib.sha256(rebuilt).hexdigest() != first


def test_the_kept_description_loads_as_the_objects_fmpy_parses(caches):
    """Kept as fmpy's classes and their slot values (cosim.fmu_archive._rebuild): loaded,
    every object and slot equals fmpy's own parse (compared through pickle's own form of
    both), on the workbench's plant."""
    import pickle

    from fmpy import read_model_description as fmpy_read

    from cosim.fmu_build import build_fmu

    fmu = Path(build_fmu("amb3dof"))
    fmu_archive.read_model_description(fmu)
    kept, = fmu_archive.extraction_root().glob("sha256-*.slots.pickle")
    assert b"_rebuild" in kept.read_bytes()
    fmu_archive._DESCRIPTIONS.clear()
    loaded = fmu_archive.read_model_description(fmu)
    assert pickle.dumps(loaded, protocol=5) == pickle.dumps(fmpy_read(str(fmu)), protocol=5)
