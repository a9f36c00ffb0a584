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
    from cosim.isolation import _shared_floats, read_progress

    progress = _shared_floats(tmp_path / ".progress", (math.nan, -1.0, 0.0))
    # on disk before any store into the mapping (a full disk fails here, not at a step)
    assert (tmp_path / ".progress").stat().st_size == 24
    assert read_progress(tmp_path) == (None, None, False)
    progress[:] = (0.125, 1.0, 1.0)
    assert read_progress(tmp_path) == (0.125, 1, True)
