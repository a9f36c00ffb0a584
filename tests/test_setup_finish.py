"""The fixed cost of one run (issue 10, end to end): the shortcuts taken in a run's set-up and
finish give what the plain code gives. No clock is asserted."""
from __future__ import annotations

from pathlib import Path

from cosim import results
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
LIFTOFF = ROOT / "scenarios" / "amb_liftoff_vssvs.toml"


class _Text(str):
    pass


class _Table(dict):
    pass


def test_the_fmu_paths_of_a_scenario_are_those_of_the_recursive_walk(tmp_path, first_written):
    """The liftoff's FMU, and in a made-up scenario: names in upper case, in str and dict
    subclasses, deep in lists, one repeated, a .fmu name of no file, a folder named .fmu,
    and values in tuples (which the hash never looked into)."""
    resolved = load_scenario(LIFTOFF).resolved
    assert results.fmu_paths(resolved) == first_written.fmu_paths(resolved)
    assert len(results.fmu_paths(resolved)) == 1
    for name in ("a.fmu", "B.FMU", "c.Fmu", "in_tuple.fmu"):
        (tmp_path / name).write_bytes(b"x")
    (tmp_path / "folder.fmu").mkdir()
    made_up = {"x": [1, 2.5, None, True, {"y": str(tmp_path / "a.fmu")}],
               "z": _Text(str(tmp_path / "B.FMU")),
               "t": _Table(deep=[[[str(tmp_path / "c.Fmu"), str(tmp_path / "a.fmu")]]]),
               "missing": str(tmp_path / "none.fmu"), "dir": str(tmp_path / "folder.fmu"),
               "tuple": (str(tmp_path / "in_tuple.fmu"),), "short": "fmu", "empty": ""}
    got = results.fmu_paths(made_up)
    assert got == first_written.fmu_paths(made_up)
    assert [Path(p).name for p in got] == ["B.FMU", "a.fmu", "c.Fmu"]


def test_the_scenario_hash_is_the_one_of_plain_file_digests_and_follows_an_edit(tmp_path,
                                                                               first_written):
    """The hash of a resolved scenario is the sha256 of its canonical JSON with each FMU's and
    each Python slave module's sha256 read from the file itself, as it was written first; an
    FMU rewritten with other bytes changes it (the digest follows the file's version)."""
    import shutil

    resolved = load_scenario(LIFTOFF).resolved
    reference = first_written.hash
    assert results.hash_resolved(resolved) == reference(resolved)
    copy = tmp_path / "plant.fmu"
    shutil.copyfile(resolved["slaves"]["plant"]["fmu"], copy)
    moved = dict(resolved, slaves=dict(resolved["slaves"], plant=dict(
        resolved["slaves"]["plant"], fmu=str(copy))))
    before = results.hash_resolved(moved)
    assert before == reference(moved)
    with open(copy, "ab") as f:        # another version of the file: another digest
        f.write(b"\0")
    assert results.hash_resolved(moved) == reference(moved) != before


def test_a_variable_is_built_as_its_dataclass_declares_it():
    """Variable's own __init__ takes the fields in their order with their declared defaults,
    and the instance stays a frozen dataclass (equal, hashed, replaced, pickled, immutable)."""
    import dataclasses
    import inspect
    import pickle

    import pytest

    from cosim.slaves.base import Variable

    params = list(inspect.signature(Variable.__init__).parameters.values())[1:]
    fields = dataclasses.fields(Variable)
    assert [p.name for p in params] == [f.name for f in fields]
    for p, f in zip(params, fields):
        expected = inspect.Parameter.empty if f.default is dataclasses.MISSING else f.default
        assert p.default == expected, f.name
    v = Variable("x", 3, "output", "m", 0.5, "continuous", "gap", "exact", "Real", (("a", 1),))
    assert dataclasses.astuple(v) == ("x", 3, "output", "m", 0.5, "continuous", "gap", "exact",
                                      "Real", (("a", 1),))
    assert Variable("x", 3, "output") == Variable(name="x", ref=3, causality="output")
    assert hash(v) == hash(pickle.loads(pickle.dumps(v))) and pickle.loads(pickle.dumps(v)) == v
    assert dataclasses.replace(v, unit="mm").unit == "mm" and v.unit == "m"
    with pytest.raises(dataclasses.FrozenInstanceError):
        v.unit = "mm"
