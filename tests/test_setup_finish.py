"""The fixed cost of one run (issue 10, end to end): the shortcuts taken in a run's set-up and
finish give what the plain code gives. No clock is asserted."""
from __future__ import annotations

import os
from pathlib import Path

from cosim import results
from cosim.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
LIFTOFF = ROOT / "scenarios" / "amb_liftoff_vssvs.toml"


def _recursive_fmu_paths(resolved) -> list[str]:
    """The walk as first written: recursive, every string lowered."""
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


class _Text(str):
    pass


class _Table(dict):
    pass


def test_the_fmu_paths_of_a_scenario_are_those_of_the_recursive_walk(tmp_path):
    """The liftoff's FMU, and in a made-up scenario: names in upper case, in str and dict
    subclasses, deep in lists, one repeated, a .fmu name of no file, a folder named .fmu,
    and values in tuples (which the hash never looked into)."""
    resolved = load_scenario(LIFTOFF).resolved
    assert results.fmu_paths(resolved) == _recursive_fmu_paths(resolved)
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
    assert got == _recursive_fmu_paths(made_up)
    assert [Path(p).name for p in got] == ["B.FMU", "a.fmu", "c.Fmu"]
