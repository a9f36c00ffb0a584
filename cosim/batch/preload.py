"""The local pool's fork server: started as soon as a local batch begins, and what it loads once
for every row.

The batch process starts the server before it imports the simulator and reads the CSV
(:func:`start_fork_server`, called by ``cosim batch`` before anything else and by
:func:`cosim.batch.run.run_batch`), so that the server's imports, 1-2 s of CPU, run on
a second core while the batch process imports and resolves the rows. What the server loads
therefore cannot depend on the rows: it is the workbench's own (:func:`server_modules`): the
simulator (:mod:`cosim.batch.worker`), the compiled time loop
(:mod:`cosim.batch.warm_loop`), every module of the workbench's controllers, sources and
metrics (a row's Python slaves and metric functions), the CLI module (which the ``cosim``
script, the batch process's main module, imports in every row process otherwise) and, when
the batch writes a report, the report machinery (:mod:`cosim.report.warm`). Anything a row
needs beyond that (its FMU's modelDescription, kept parsed on disk, about 1 ms; a user's slave
module) the row loads itself.

The batch process names the modules and its own folder in :data:`ENV` (JSON ``{"modules":
[...], "cwd": ...}``) in the environment of the server only; importing this module with :data:`ENV` set (what the server
does) imports them in order. Each is tried on its own and any failure is left to the rows
that need the module, which report it: an exception here would kill the fork server and with
it every row.
"""
from __future__ import annotations

import contextlib
import gc
import importlib
import json
import os
import pkgutil
import sys
from pathlib import Path

#: Environment variable the batch process sets for its fork server, and only there.
ENV = "COSIM_BATCH_PRELOAD"
#: Imported first, before the preload: the rows ignore Ctrl-C (see the module).
_FIRST = "cosim.rows_ignore_ctrl_c"
#: Packages whose every module the server imports: the Python slaves and metric functions a
#: scenario of the workbench can name (``cosim.controllers.zero_power:ZeroPowerPID``,
#: ``cosim.metrics.maglev:maglev_stiffness``); about 15 ms on top of the simulator.
_PACKAGES = ("cosim.controllers", "cosim.sources", "cosim.metrics")
_MODULES = ("cosim.sensitivity",)
#: The CLI, which a row process forked from the server runs again as its ``__mp_main__`` when
#: the batch process is the ``cosim`` script (about 10 ms a row otherwise). Not when the batch
#: process runs it as ``python -m cosim.cli``: a row then executes the module's code afresh,
#: which must not find it imported already.
_CLI = "cosim.cli"

#: The folder holding the ``cosim`` package this process imported, where the server starts.
_IMPORT_ROOT = Path(__file__).resolve().parents[2]
#: The pid of the server started here and the modules it loads (None: none started yet).
_served: tuple[int, tuple[str, ...]] | None = None


def server_modules(report: bool) -> list[str]:
    """The modules the fork server imports, in order: the simulator, the compiled loop, the
    workbench's slave and metric modules, and the report machinery if ``report``."""
    names = ["cosim.batch.worker", "cosim.batch.warm_loop"]
    for package in _PACKAGES:
        # Listed from the files, not imported: this runs in the batch process before its
        # own imports.
        folder = Path(__file__).parents[1].joinpath(*package.split(".")[1:])
        names.append(package)
        names += sorted(f"{package}.{m.name}" for m in pkgutil.iter_modules([str(folder)]))
    names += _MODULES
    main = sys.modules.get("__main__")
    if getattr(getattr(main, "__spec__", None), "name", None) != _CLI:
        names.append(_CLI)
    if report:
        names.append("cosim.report.warm")
    return names


def start_fork_server(report: bool) -> int:
    """Start the local pool's fork server (if not running already with at least these modules)
    and return its pid. Returns at once: the server loads its modules in its own process, and
    the first row forked from it waits for that."""
    global _served
    import multiprocessing
    from multiprocessing import forkserver

    wanted = tuple(server_modules(report))
    server = forkserver._forkserver
    if _served is not None and server._forkserver_pid == _served[0] and not \
            set(wanted) <= set(_served[1]):
        # A server of an earlier batch without the report machinery: every row would load
        # it for itself. Closing its "alive" pipe ends it (rows it forked run on).
        server._stop()
    previous = os.environ.get(ENV)
    here = os.getcwd()
    os.environ[ENV] = json.dumps({"modules": list(wanted), "cwd": here})
    try:
        multiprocessing.get_context("forkserver").set_forkserver_preload(
            [_FIRST, __name__])
        # The server is a `python -c` process, whose path begins with its current folder: a
        # `cosim` package in the batch's folder (another checkout) would be what it imports.
        # Started in the folder this workbench is imported from, it loads this one and goes
        # back to the batch's folder (the spec's "cwd") before it loads the rest.
        os.chdir(_IMPORT_ROOT)
        try:
            forkserver.ensure_running()
        finally:
            os.chdir(here)
    finally:
        # Only the server reads it: this process, its later children and a later batch that
        # imports this module in a fresh interpreter do not preload anything.
        if previous is None:
            os.environ.pop(ENV, None)
        else:
            os.environ[ENV] = previous
    if _served is None or _served[0] != server._forkserver_pid:
        _served = (server._forkserver_pid, wanted)
    return server._forkserver_pid


def preload(spec: dict) -> None:
    """Return to the batch's folder ``spec["cwd"]``, where the rows start, and import
    ``spec["modules"]`` in order, each on its own; failures are left to the rows.

    The garbage collector is off meanwhile (:func:`collector_off`): the first row starts
    when the server's imports are done."""
    if spec.get("cwd"):
        os.chdir(spec["cwd"])
    with collector_off():
        for name in spec.get("modules", ()):
            with contextlib.suppress(Exception, SystemExit):
                importlib.import_module(name)


@contextlib.contextmanager
def collector_off(freeze: bool = True):
    """Imports (and a batch's planning) without the cyclic garbage collector: importing
    pandas, pydantic and the simulator makes objects (some 150,000) that live as long as the
    process, and the collections their allocations trigger walk them again and again (paired
    in fresh interpreters: about a tenth of the fork server's preload, 7% of the batch
    process's imports and planning). At the end the collector is on again, and with
    ``freeze`` what was made is frozen (``gc.freeze``: out of every later collection's
    reach, as each row freezes its own imports; for the fork server, whose every object lives
    as long as it does). Nested uses leave it to the outermost."""
    if not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        if freeze:
            gc.freeze()
        gc.enable()


with contextlib.suppress(ValueError, AttributeError):
    preload(json.loads(os.environ.get(ENV) or "{}"))
