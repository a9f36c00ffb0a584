"""The shortcuts that keep the fixed cost of one run small (issue 10): each one gives what the
long way gives, and notices when what it shortcuts changes."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from cosim.metrics import compute_metrics
from cosim.metrics.core import DEFINITIONS, METRICS, STATE, metric, value_name


@pytest.fixture
def scratch_metric():
    """A metric name registered by a test, removed afterwards."""
    name = "fixed_cost_probe"
    yield name
    DEFINITIONS.pop(name, None)
    METRICS._info.pop(name, None)


def test_a_metric_defined_again_names_its_values_by_its_new_options(scratch_metric):
    # value_name keeps each metric's state options once found; another definition under the
    # same name must name the values by its own options, not by the first one's.
    def probe(t, x):
        """Probe."""
        return 0.0
    probe.__name__ = scratch_metric
    metric("s")(probe)
    first = DEFINITIONS[scratch_metric]
    assert value_name(scratch_metric, ("plant.mode",), {"state": "lift"}) == \
        f"{scratch_metric}_mode"
    DEFINITIONS[scratch_metric] = dataclasses.replace(
        first, reads="state", options={**first.options, "state": (None, STATE)})
    assert value_name(scratch_metric, ("plant.mode",), {"state": "lift"}) == \
        f"{scratch_metric}_mode_lift"


def test_metrics_sharing_a_window_each_see_their_own_window():
    # One mask per window: two windows in one table must not be mixed up, and a metric of the
    # same window gives what it gives alone.
    t = np.linspace(0.0, 1.0, 1001)
    df = pd.DataFrame({"time": t, "plant.x": np.sin(7 * t), "plant.y": t ** 2})
    spec = {"steady_offset": [{"variables": ["plant.x"], "window": [0.5, 1.0]},
                              {"variables": ["plant.y"], "window": [0.0, 0.25]}],
            "limit_cycle_amplitude": {"variables": ["plant.x"], "window": [0.5, 1.0]}}
    both = compute_metrics(df, spec)
    late = t[(t >= 0.5) & (t <= 1.0)]
    early = t[t <= 0.25]
    # the closed form of each mean over its window (the trapezoid of the samples)
    assert both["steady_offset_x"] == pytest.approx(
        np.trapezoid(np.sin(7 * late), late) / 0.5, rel=1e-12)
    assert both["steady_offset_y"] == pytest.approx(np.trapezoid(early ** 2, early) / 0.25,
                                                    rel=1e-12)
    for name, entries in spec.items():
        for entry in entries if isinstance(entries, list) else [entries]:
            for key, value in compute_metrics(df, {name: entry}).items():
                assert both[key] == value


def test_the_progress_file_of_a_child_is_written_before_the_run_and_through_its_array(tmp_path):
    from cosim.isolation import _mapped_file, read_progress

    initial = np.array([math.nan, -1.0, 0.0]).tobytes()
    progress = np.frombuffer(_mapped_file(tmp_path / ".progress", 24, 0o666, initial),
                             dtype=np.float64)
    # on disk before any store into the mapping (a full disk fails here, not at a step)
    assert (tmp_path / ".progress").stat().st_size == 24
    assert read_progress(tmp_path) == (None, None, False)
    progress[:] = (0.125, 1.0, 1.0)
    assert read_progress(tmp_path) == (0.125, 1, True)


# --- the FMU's variable table and facts, kept for the next process --------------------------

@pytest.fixture
def own_root(tmp_path, monkeypatch):
    """An extraction root of the test's own, so the kept files are the test's."""
    monkeypatch.setenv("COSIM_EXTRACT_DIR", str(tmp_path / "fmus"))
    return tmp_path / "fmus"


@pytest.fixture
def reads(monkeypatch):
    """Count the validated modelDescription reads of :mod:`cosim.fmu_archive`."""
    import cosim.fmu_archive as archive
    count = []
    original = archive.read_model_description

    def counted(path, validate=True):
        count.append(path)
        return original(path, validate=validate)
    monkeypatch.setattr(archive, "read_model_description", counted)
    archive._DESCRIPTIONS.clear()   # this process's parse, so that a read is a read
    return count


def _table_of(slave) -> dict:
    return {"variables": slave.variables, "scale": slave._scale, "offset": slave._offset,
            "typed": slave._typed, "strings": slave.strings, "unsupported": slave.unsupported,
            "warnings": slave.warnings, "units": slave.declared_units,
            "string outputs": slave.string_outputs, "elements": slave._elements,
            "arrays": slave.arrays, "guid": slave.guid, "fmi": slave.fmi_version}


def test_a_slave_from_the_kept_table_is_the_slave_from_the_description(own_root, reads):
    from cosim.fmu_archive import read_model_description
    from cosim.fmu_build import build_fmu
    from cosim.slaves.fmu_kept import Facts, kept_path
    from cosim.slaves.fmu_slave import FmuSlave, open_fmu

    path = build_fmu("amb3dof")
    md = read_model_description(str(path))
    from_md = FmuSlave(path, model_description=md)
    first = open_fmu(path)           # works the table out (the description read above) ...
    assert kept_path(path).is_file()  # ... and keeps it
    reads.clear()
    kept = open_fmu(path)            # the next one: no description read at all
    assert reads == []
    assert _table_of(kept) == _table_of(from_md) == _table_of(first)
    assert kept.facts == Facts.of(md)
    assert kept.model_description.guid == md.guid   # read when asked for
    assert len(reads) == 1


def test_a_kept_table_of_other_code_or_unreadable_is_not_used(own_root, reads, monkeypatch):
    from cosim.fmu_build import build_fmu
    from cosim.slaves import fmu_kept
    from cosim.slaves.fmu_slave import open_fmu

    path = build_fmu("amb3dof")
    reference = _table_of(open_fmu(path))
    # the code that works the table out changed: its tag, and so the kept file, is another
    monkeypatch.setattr(fmu_kept, "CODE_TAG", "another-version-of-the-code")
    reads.clear()
    assert _table_of(open_fmu(path)) == reference
    assert len(reads) == 1 and fmu_kept.kept_path(path).is_file()
    # a kept file renamed into this tag's name but written by other code
    kept = fmu_kept.kept_path(path)
    import pickle
    tag, facts, state = pickle.loads(kept.read_bytes())
    kept.write_bytes(pickle.dumps(("yet-another", facts, state)))
    assert fmu_kept.load(path) is None
    # and a truncated one
    kept.write_bytes(kept.read_bytes()[:40])
    reads.clear()
    assert _table_of(open_fmu(path)) == reference
    assert len(reads) == 1
    assert fmu_kept.load(path) is not None   # kept again, whole


def test_an_unreadable_description_is_still_named_with_its_fmu(own_root, tmp_path):
    import zipfile

    from cosim.errors import ConfigurationError
    from cosim.slaves.fmu_slave import open_fmu

    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(broken, "w") as z:
        z.writestr("modelDescription.xml", "<fmiModelDescription")
    with pytest.raises(ConfigurationError, match="broken.fmu.*cannot read modelDescription"):
        open_fmu(broken)
