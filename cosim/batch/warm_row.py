"""What every row process needs loaded before its job arrives, imported once by the fork
server of the local pool (through :mod:`cosim.batch.warm_loop`) and by a ``python -m
cosim.batch.worker`` child (a ``cosim run``, a Dask row) when it starts: every row then starts
with the simulator loaded instead of importing numpy, pandas, pyarrow and fmpy again.

A process that only plans, installs or reports rows (the batch process, a ``cosim run`` parent,
a Dask worker) imports :mod:`cosim.batch.worker` without this.
"""
from __future__ import annotations

import contextlib
import importlib
import threading

from cosim.provenance import source_revision
from cosim.results import versions

# The source revision (two git calls, cached for the process: the rows run the code loaded
# here) is asked in a thread while the modules below import: 10-20 ms of waiting on git that
# would otherwise come before the first row.
_revision = threading.Thread(target=source_revision, name="cosim-source-revision")
_revision.start()

#: The simulator's modules; the second line is what a run imports on first use (the
#: crash spooler, the modelDescription's XML parser and validation, the side channels, pandas'
#: string columns, pyarrow.dataset, which reading a parquet file imports): inside the duration
#: they cost 10-20 ms of a 0.3 s liftoff, and about 60 ms of a maglev row's CPU without
#: cached bytecode.
WARM_MODULES = ("cosim.scenario.run", "cosim.master.execution", "cosim.slaves.fmu_slave",
                "fmpy.fmi2", "fmpy.fmi3", "pyarrow.parquet",
                "cosim.isolation", "cosim.fmu_archive", "cosim.interop.string_links",
                "cosim.interop.side_record", "fmpy.validation", "lxml.etree",
                "pyarrow.pandas_compat", "pyarrow.dataset")
for _name in WARM_MODULES:
    with contextlib.suppress(ImportError):
        importlib.import_module(_name)
# Looked up once here, not in every row process forked from the fork server: the package
# versions (of the packages imported above), and the source revision.
versions()
_revision.join()


def _warm_pandas() -> None:
    """pandas' first tables with string column labels set up its arrow string type and bring
    its code in (about 3 ms for the first recording, then 0.3 ms): paid once here, with
    tables built as :meth:`cosim.master.observers.Recorder.dataframe` builds them, rather
    than in every row's finish."""
    with contextlib.suppress(ImportError):
        import numpy
        import pandas
        for n in range(3):
            labels = ["time"] + [f"warm.{n}.{i}" for i in range(24)]
            frame = pandas.DataFrame(numpy.zeros((len(labels), 2)).T, columns=labels,
                                     copy=False)
            frame[labels[-1]].to_numpy(dtype=float)


_warm_pandas()
