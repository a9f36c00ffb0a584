"""Files the workbench keeps for a later process: the FMUs' digests, parsed modelDescriptions and
variable tables beside the shared extractions (:mod:`cosim.fmu_archive`,
:mod:`cosim.slaves.fmu_kept`), and the solved VSSVS designs and compiled laws
(:mod:`cosim.design.vssvs`, :mod:`cosim.controllers.vssvs`).

Each is only a shortcut: its reader checks what it reads and works it out again otherwise. So
keeping one must never fail a run, and must never leave half a file for the next reader.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def keep_file(path: Path, data: bytes | str, folder_mode: int = 0o777) -> bool:
    """Write ``data`` to ``path`` whole or not at all; False if it could not be kept (no room,
    no rights: the next process is only slower), with nothing left behind.

    The temporary file beside ``path`` is named after this process (``<pid>-...``: what
    :func:`cosim.fmu_archive.remove_stale_extractions` sweeps after a killed process) and
    renamed into place, so two processes keeping the same file leave one complete copy. A
    missing folder is made with ``folder_mode``.
    """
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=folder_mode)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{os.getpid()}-")
        with os.fdopen(fd, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
        os.replace(tmp, path)
        return True
    except OSError:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        return False
