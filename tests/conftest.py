"""Make the repository importable in every process the tests start (row processes of
``cosim batch``, Dask workers, ``python -m cosim ...`` subprocesses), so that scenarios can name
test slaves such as ``tests.fixtures.toy:Oscillator``."""
import os
import sys
from pathlib import Path

ROOT = str(Path(__file__).resolve().parent.parent)
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
_paths = os.environ.get("PYTHONPATH", "").split(os.pathsep)
if ROOT not in _paths:
    os.environ["PYTHONPATH"] = os.pathsep.join([ROOT] + [p for p in _paths if p])
