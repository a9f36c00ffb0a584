"""A batch row's failing column comes from the resolver's error (ConfigurationError.key): the
scenario is loaded once per row, not once more per column to find the culprit; and each row's
outcome carries its experiment kind, so summary.csv needs no second read of run.json.
"""
from __future__ import annotations

import gc
import json
import subprocess
import sys
import textwrap
import threading
from pathlib import Path

import pytest

import cosim.batch.plan
import cosim.fmu_build
import cosim.results
import cosim.scenario
import cosim.scenario.resolve
from cosim.batch import run_batch
from cosim.batch.csv import parse_row
from cosim.batch.csv import read_batch_csv
from cosim.batch.plan import _resolve, plan_rows
from cosim.errors import ConfigurationError
from cosim.results import hash_resolved
from cosim.scenario import load_scenario
from cosim.scenario.resolve import shared_reads
from tests.test_batch import SCENARIO, write_csv


def _with_event_and_facts(tmp_path: Path, event: bool = True) -> Path:
    """The toy oscillator with facts naming a liftoff and a timed event at 1 s (resolved, not
    run: only its time is checked against the run's)."""
    text = SCENARIO.read_text().replace(
        "[experiment]", '[facts]\nexperiment = "liftoff"\n\n[experiment]')
    if event:
        text += '\n[[events]]\nname = "push"\nat = "1 s"\nset = { "plant.k" = 120.0 }\n'
    path = tmp_path / "toy.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("overrides, key", [
    ({"plant.x9": "1"}, "plant.x9"),
    ({"controller.kp": "80", "plant.x0": "1 kg"}, "plant.x0"),
    ({"plant.x0": "1 mm", "experiment.stop_time": "0.5 s"}, "experiment.stop_time"),
    ({"events.push.at": "9 s"}, "events.push.at"),
    ({"slaves.controller.python": "tests.fixtures.toy:Oscillator"}, "slaves.controller.python"),
    ({"slaves.controller.python": 3}, "slaves.controller.python"),
])
def test_the_resolver_names_the_override_at_fault(tmp_path, overrides, key):
    path = _with_event_and_facts(tmp_path)
    with pytest.raises(ConfigurationError) as err:
        load_scenario(path, overrides)
    assert err.value.key == key, str(err.value)


def test_a_broken_file_is_the_scenario_at_fault_whatever_the_overrides(tmp_path):
    path = _with_event_and_facts(tmp_path)
    path.write_text(path.read_text().replace('band = "0.1 mm"', 'band = "0.1 kg"'))
    with pytest.raises(ConfigurationError) as err:
        load_scenario(path, {"plant.x0": "2 mm", "controller.kp": 80})
    assert err.value.key == "scenario" and "kg" in str(err.value)


def test_a_failing_row_loads_its_scenario_once(tmp_path, monkeypatch):
    path = _with_event_and_facts(tmp_path)
    loads = []
    real = cosim.scenario.resolve.load_data

    def counting(*args, **kwargs):
        loads.append(kwargs.get("overrides"))
        return real(*args, **kwargs)

    monkeypatch.setattr(cosim.scenario.resolve, "load_data", counting)
    header = ["run_id", "scenario", "controller.kp", "experiment.stop_time", "plant.x0"]
    row = parse_row(2, header, ["r", str(path), "80", "2 s", "1 kg"])
    # the resolution a planned row and a deferred one (resolved in its row process) share
    with pytest.raises(ConfigurationError) as err:
        _resolve(row, path, tmp_path)
    assert "row 'r' (line 2), column 'plant.x0'" in str(err.value) and "kg" in str(err.value)
    # Before the resolver named the key, this row loaded the scenario 5 times: once with the
    # row, once alone, then with each override alone until one failed.
    assert len(loads) == 1


def test_each_outcome_carries_the_experiment_kind_of_its_run_json(tmp_path):
    path = _with_event_and_facts(tmp_path, event=False)
    csv_path = write_csv(tmp_path / "b.csv", ["run_id", "scenario", "plant.x0"],
                         [["a", str(path), "2 mm"], ["bad", str(path), "1 kg"]])
    out = tmp_path / "out"
    first = run_batch(csv_path, out_dir=out, workers=1, report=False,
                      allow_modules=("tests.fixtures",))
    again = run_batch(csv_path, out_dir=out, workers=1, report=False,
                      allow_modules=("tests.fixtures",))
    for result in (first, again):
        by_id = {r.run_id: r for r in result.rows}
        facts = json.loads((out / "a" / "run.json").read_text())["facts"]["experiment"]
        assert by_id["a"].kind == facts == "liftoff" and by_id["a"].status == "ok"
        assert by_id["bad"].kind == "other" and by_id["bad"].status == "failed"
    assert [r.skipped for r in again.rows] == [True, False]


PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper.csv"


def test_the_paper_batch_plans_each_row_as_a_lone_resolution_would(tmp_path, first_written):
    # The planned rows share their reads (one parse per scenario file, one build per plant,
    # one modelDescription per FMU): each row's resolved scenario and hash must be the ones a
    # fresh load_scenario of that row alone gives, hashed as the hash was first written.
    rows = read_batch_csv(PAPER).rows
    planned = list(plan_rows(rows, PAPER, tmp_path, False, ()))
    assert len(planned) == len(rows) == 86
    assert len({str(r.scenario) for r in rows}) < len(rows)   # rows share scenario files
    for row, (outcome, job) in zip(rows, planned):
        assert outcome is None, outcome
        alone = load_scenario(PAPER.parent / row.scenario, overrides=dict(row.overrides),
                              override_base=PAPER.parent).resolved
        assert job.payload["resolved"] == alone, row.run_id
        assert job.payload["row_hash"] == hash_resolved(alone) == first_written.hash(alone), \
            row.run_id


def test_resolutions_share_a_plants_build_only_inside_shared_reads(monkeypatch):
    builds = []
    real = cosim.fmu_build.build_fmu

    def counting(name, *args, **kwargs):
        builds.append(name)
        return real(name, *args, **kwargs)

    monkeypatch.setattr(cosim.fmu_build, "build_fmu", counting)
    scenario = PAPER.parent / "maglev_stiffness.toml"
    with shared_reads():
        shared = [load_scenario(scenario, {"controller.kp": kp}).resolved
                  for kp in (4000, 4600, 5800)]
    assert builds == ["hybrid_maglev"]
    # Outside the block every resolution builds for itself (and sees an edited source).
    alone = [load_scenario(scenario, {"controller.kp": kp}).resolved for kp in (4000, 4600)]
    assert builds == ["hybrid_maglev"] * 3
    assert shared[:2] == alone
    # The block is the planning thread's own: a resolution in another thread meanwhile
    # builds for itself.
    with shared_reads():
        load_scenario(scenario)
        other = threading.Thread(target=load_scenario, args=(scenario,))
        other.start()
        other.join()
        load_scenario(scenario)
    assert builds == ["hybrid_maglev"] * 5


def test_a_planned_row_of_a_broken_file_names_it_as_the_loader_does(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[experiment\n')
    with pytest.raises(ConfigurationError) as direct:
        load_scenario(bad)
    csv_path = write_csv(tmp_path / "b.csv", ["run_id", "scenario"], [["r", "bad.toml"]])
    [(outcome, job)] = plan_rows(read_batch_csv(csv_path).rows, csv_path, tmp_path / "out",
                                 False, ())
    assert job is None and outcome.status == "failed"
    assert outcome.error == f"row 'r' (line 2), column 'scenario': {direct.value}"


def test_the_planning_and_the_batch_commands_imports_run_without_collections(tmp_path,
                                                                              monkeypatch):
    # Planning: no collection while a row is planned, the collector on afterwards.
    rows = read_batch_csv(PAPER).rows[:12]
    collections, planning = [], []
    real = cosim.batch.plan._plan

    def timed(*args, **kwargs):
        planning.append(True)
        try:
            return real(*args, **kwargs)
        finally:
            planning.pop()

    def count(phase, info):
        if phase == "start" and planning:
            collections.append(info["generation"])

    monkeypatch.setattr(cosim.batch.plan, "_plan", timed)
    gc.callbacks.append(count)
    try:
        planned = list(plan_rows(rows, PAPER, tmp_path, False, ()))
    finally:
        gc.callbacks.remove(count)
    assert all(job is not None for _, job in planned)
    assert collections == [] and gc.isenabled()
    # The `cosim batch` command's imports (a fresh interpreter: nothing imported yet).
    code = textwrap.dedent("""
        import argparse, gc, json, sys
        import cosim.cli
        during = []

        def seen(phase, info):
            run = sys.modules.get("cosim.batch.run")
            if phase == "start" and run is not None and not hasattr(run, "run_batch"):
                during.append(info["generation"])

        gc.callbacks.append(seen)
        args = argparse.Namespace(csv="missing.csv", out=None, workers=None, timeout=None,
                                  scheduler="tcp://127.0.0.1:1", rerun=False, no_report=True,
                                  allow_module=[])
        try:
            cosim.cli._batch(args)
        except Exception as exc:
            print(type(exc).__name__)
        print(json.dumps([during, gc.isenabled()]))
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert lines[0] == "ConfigurationError" and json.loads(lines[-1]) == [[], True]


def test_batch_json_names_the_package_versions_looked_up_after_the_planning(tmp_path):
    path = _with_event_and_facts(tmp_path, event=False)
    csv_path = write_csv(tmp_path / "b.csv", ["run_id", "scenario"], [["a", str(path)]])
    assert run_batch(csv_path, out_dir=tmp_path / "out", workers=1, report=False,
                     allow_modules=("tests.fixtures",)).all_ok
    recorded = json.loads((tmp_path / "out" / "batch.json").read_text())["versions"]
    assert set(recorded) == {"python", "platform", "cosim", "fmpy", "numpy", "scipy", "pandas",
                             "pyarrow"}
    assert recorded == cosim.results.versions() and recorded["pandas"] and recorded["fmpy"]
