"""cosim: run magnetic-bearing and maglev control experiments as FMU co-simulations.

Plants are FMUs compiled from C on first use (gcc), controllers are Python; a scenario file
(TOML) describes one experiment, a CSV batch many. Start with the papers' experiments:

    cosim examples --copy ex                      copy the example scenarios and batches
    cosim run ex/amb_liftoff_pid.toml             one experiment: metrics, events, HTML report
    cosim batch ex/paper.csv                      every experiment of both papers

This module only parses arguments; every command calls the library (``cosim.run`` and friends).
"""
from __future__ import annotations

import argparse
import os
import sys
import textwrap

from cosim import __version__
from cosim.errors import CosimError, Interrupted

#: Exit status of a command whose reader went away (``cosim fmu info amb3dof | head``): 128 +
#: SIGPIPE, what a shell reports for tools killed by the broken pipe.
EXIT_BROKEN_PIPE = 141
#: Exit status after Ctrl-C: 128 + SIGINT.
EXIT_INTERRUPTED = 130


def _overrides(pairs: list[str], option: str = "--set") -> dict[str, str]:
    from cosim.names import split_assignment
    return dict(split_assignment(pair, option) for pair in pairs or [])


def _fmu_build(a):
    from cosim.fmu_build import build_all, build_fmu
    paths = ([build_fmu(a.name, force=a.force, fmi_version=a.fmi)] if a.name
             else build_all(force=a.force, fmi_version=a.fmi))
    for p in paths:
        print(p)


def _fmu_info(a):
    from cosim.fmu_build import format_fmu_info
    print(format_fmu_info(a.path))


def _fmu_check(a):
    from cosim.interop.check import check_fmu, format_problems, parse_cli_map
    problems = check_fmu(a.path, role=a.role, mapping=parse_cli_map(a.map))
    print(format_problems(problems))
    return 1 if any(p.severity == "error" for p in problems) else 0


def _fmu_export(a):
    from cosim.interop.export import export_controller
    print(export_controller(a.target, out_dir=a.out, fmi_version=a.fmi))


def _run(a):
    from cosim.isolation import run_scenario_isolated
    result = run_scenario_isolated(a.scenario, overrides=_overrides(a.set), out_dir=a.out,
                                   report=not a.no_report, timeout=a.timeout)
    print(result.summary())
    if not result.ok:
        print(f"cosim: error: {result.error}", file=sys.stderr)
    elif result.report_error:
        print(f"cosim: error: the report could not be written: {result.report_error}; the "
              f"run's results are in {str(result.out_dir)!r}", file=sys.stderr)
    return 0 if result.ok and not result.report_error else 1


def _ssp_export(a):
    from cosim.scenario import load_scenario
    from cosim.ssp import export_ssp
    path, notes = export_ssp(load_scenario(a.scenario, _overrides(a.set)), a.out,
                             fmi_version=a.fmi)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    print(path)


def _batch(a):
    from cosim.batch.preload import collector_off
    with collector_off(freeze=False):   # the batch's imports (see there)
        from cosim.batch import run_batch
    summary = run_batch(a.csv, out_dir=a.out, workers=a.workers, scheduler=a.scheduler,
                        timeout=a.timeout, rerun=a.rerun, report=not a.no_report,
                        allow_modules=a.allow_module)
    return 0 if summary.all_ok and not summary.report_failed else 1


def _examples(a):
    from cosim.package_data import copy_examples, examples, list_examples
    if a.copy:
        try:
            copied = copy_examples(a.copy)
        except FileExistsError as exc:
            raise CosimError(str(exc)) from None
        for p in copied:
            print(p)
        return 0
    print(f"examples in {examples()} (copy them with: cosim examples --copy DIR)")
    for p in list_examples():
        print(f"  {p.name:<24} {_first_line(p)}")
    return 0


def _first_line(path) -> str:
    """What an example is: the first line of a scenario's description, or a batch's row count."""
    if path.suffix == ".csv":
        rows = sum(1 for line in path.read_text(encoding="utf-8").splitlines()[1:] if line.strip())
        return f"batch of {rows} rows"
    from cosim.toml_compat import tomllib
    try:
        desc = tomllib.loads(path.read_text(encoding="utf-8")).get("description", "")
    except (OSError, tomllib.TOMLDecodeError) as exc:
        return f"(unreadable: {exc})"
    return next((line.strip() for line in desc.splitlines() if line.strip()), "")


def _report(a):
    from cosim.report import write_report
    print(write_report(a.dir))


def _export(a):
    from cosim.export import export_run
    print(export_run(a.run, fmt=a.format, variables=a.variables, out=a.out))


def _plot(a):
    from cosim.report.plot import plot_run
    print(plot_run(a.run, a.variables, a.out))


def _design(a):
    from cosim.design_commands import vssvs_design
    from cosim.interop.check import parse_cli_map
    print(vssvs_design(paper=a.paper, plant=a.plant, axis=a.axis, overrides=_overrides(a.set),
                           mapping=parse_cli_map(a.map)))


def _design_five_axis(a):
    from cosim.design.flywheel_gains import design_from_args
    from cosim.fmu_build import build_fmu
    path = a.plant if a.plant.endswith(".fmu") else str(build_fmu(a.plant))
    print(design_from_args(path, bandwidth=a.bandwidth, zeta=a.zeta,
                           integral_ratio=a.integral_ratio, speeds=a.omega, zone=a.zone,
                           law_sets=_overrides(a.set),
                           plant_sets=_overrides(a.plant_set, "--plant-set"),
                           out=a.out, scenario=a.scenario, run_id=a.run_id))


def _linearize(a):
    from cosim.design_commands import linearize_command
    from cosim.interop.check import parse_cli_map
    print(linearize_command(a.fmu, axis=a.axis, overrides=_overrides(a.set),
                            mapping=parse_cli_map(a.map), omega=a.omega, cross_gain=a.cross_gain))


def _examples_epilog(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _add(sub, name: str, help_: str, description: str, examples: tuple[str, ...]):
    """A subcommand whose --help shows its description and worked examples."""
    return sub.add_parser(name, help=help_, description=textwrap.dedent(description).strip(),
                          epilog=_examples_epilog(*examples),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


_SET_HELP = ("override a scenario value, repeatable: dotted key (experiment.stop_time, "
             "plant.x0 for slaves.plant.parameters.x0, controller.kp_x, events.NAME.at ...) = "
             "number in SI or string with a unit ('0.2 mm')")


_DESCRIPTION = """\
Run magnetic-bearing and maglev control experiments as FMU co-simulations. Plants are FMUs
compiled from C on first use (gcc), controllers are Python, a scenario file (TOML) describes
one experiment and a CSV batch many. The papers' experiments ship with cosim: copy them with
'cosim examples --copy DIR'."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="cosim", description=_DESCRIPTION,
        epilog=_examples_epilog(
            "cosim examples --copy ex && cosim run ex/amb_liftoff_pid.toml",
            "cosim run ex/amb_liftoff_pid.toml --set controller.kp_x=20000 --out try",
            "cosim batch ex/paper.csv --workers 2",
            "cosim fmu info amb3dof",
            "cosim COMMAND --help"),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"cosim {__version__}")
    p.add_argument("--debug", action="store_true",
                   help="show the Python traceback of an error (accepted anywhere)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    ex = _add(sub, "examples", "list the papers' example scenarios and batches, or copy them", """
        The scenarios and batches of the two papers ship with cosim. Without --copy, list
        them with their one-line descriptions; with --copy DIR, copy them into DIR (created
        if missing; existing files are never overwritten).""",
              ("cosim examples", "cosim examples --copy ex && cosim run ex/amb_liftoff_pid.toml"))
    ex.add_argument("--copy", metavar="DIR", help="copy every example into DIR")
    ex.set_defaults(func=_examples)

    fmu = _add(sub, "fmu", "build, inspect, check and export FMUs", """
        The plant FMUs are compiled from C with gcc against fmpy's FMI headers and cached by a
        hash of their sources; third-party FMUs can be checked against our interface; our
        Python controllers can be exported as FMUs for other tools.""",
               ("cosim fmu build", "cosim fmu info amb3dof",
                "cosim fmu check vendor.fmu --as amb-plant --map x=rotor.x_pos",
                "cosim fmu export-controller cosim.controllers.pid:DecentralizedPID --out out"))
    fsub = fmu.add_subparsers(dest="fmu_command", required=True, metavar="FMU_COMMAND")
    b = _add(fsub, "build", "compile a plant FMU (cached by a hash of its sources)", """
        Compile one plant (or all) into an FMI 2.0 FMU (Co-Simulation + Model Exchange) and
        print its path. Scenarios build their plants on first use, so this is only needed to
        take an FMU elsewhere or to see compiler errors first.""",
             ("cosim fmu build", "cosim fmu build amb3dof --force"))
    b.add_argument("name", nargs="?", help="plant name (amb3dof, hybrid_maglev; default: all)")
    b.add_argument("--force", action="store_true", help="rebuild even if cached")
    b.add_argument("--fmi", choices=["2", "3"], default="2",
                   help="FMI version (default 2); both build CS + ME from the same model.c")
    b.set_defaults(func=_fmu_build)
    i = _add(fsub, "info", "list the variables of an FMU", """
        Variables of an FMU (ours or anyone's) with causality, variability, SI unit, display
        unit and start value.""",
             ("cosim fmu info amb3dof", "cosim fmu info vendor.fmu | grep input"))
    i.add_argument("path", help=".fmu file or built-in plant name")
    i.set_defaults(func=_fmu_info)
    c = _add(fsub, "check", "check a third-party FMU against our interface", """
        Can this FMU stand in for our plant or controller? Lists every problem (missing
        variable, wrong causality, unit that cannot be converted); exit status 1 if any is an
        error.""",
             ("cosim fmu check vendor.fmu --as amb-plant",
              "cosim fmu check vendor.fmu --as amb-plant --map x=rotor.x_pos --map y=rotor.y_pos"))
    c.add_argument("path", help="the .fmu file to check")
    c.add_argument("--as", dest="role", required=True, choices=["amb-plant", "controller"],
                   help="the part it should play: our amb3dof plant or our AMB controller")
    c.add_argument("--map", action="append", default=[], metavar="OURS=THEIRS",
                   help="variable map from our interface name to theirs, or to a "
                   "TOML table: x={ name = \"rotor.x\", unit = \"mm\" }")
    c.set_defaults(func=_fmu_check)
    e = _add(fsub, "export-controller", "package a Python controller as an FMU", """
        Package a controller class (a cosim PythonSlave) as a Co-Simulation FMU that other
        tools can run (it needs Python with cosim in the host). Needs the export extra:
        pip install "cosim[export]".""",
             ("cosim fmu export-controller cosim.controllers.pid:DecentralizedPID --out out",
              "cosim fmu export-controller cosim.controllers.vssvs:VSSVS --out out --fmi 3"))
    e.add_argument("target", metavar="MODULE:CLASS", help="importable controller class")
    e.add_argument("--out", required=True, metavar="DIR", help="folder that receives CLASS.fmu")
    e.add_argument("--fmi", choices=["2", "3"], default="2", help="FMI version (default 2)")
    e.set_defaults(func=_fmu_export)

    r = _add(sub, "run", "run one scenario", """
        Run one scenario file: prints the status, the metrics in display units and the events,
        and writes the run folder (run.json, metrics.json, timeseries.parquet) and its HTML
        report. Exit status 1 if the run failed (its data up to the failure is kept).""",
             ("cosim run ex/amb_liftoff_pid.toml", "cosim run liftoff.ssp --set experiment.step=1e-4",
              "cosim run ex/amb_liftoff_pid.toml --set controller.kp_x=20000 --out try",
              "cosim run ex/amb_5000rpm_pid.toml --set experiment.stop_time='0.5 s' --no-report"))
    r.add_argument("scenario", help="scenario TOML file or SSP package (.ssp)")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=_SET_HELP)
    r.add_argument("--out", metavar="DIR",
                   help="output folder (default reports/<scenario name>)")
    r.add_argument("--no-report", action="store_true", help="skip the HTML report")
    r.add_argument("--timeout", type=float, help="stop the simulation after S seconds (wall)")
    r.set_defaults(func=_run)

    sp = _add(sub, "ssp", "SSP 1.0 packages: export a scenario's system", """
        Write a scenario's system as an SSP 1.0 package that other tools (OSP libcosim,
        OMSimulator, FMPy) run: the plants' FMUs, the controllers exported as FMUs, the
        connections and units (SSD), the parameters (SSV) and the experiment. Run an .ssp with
        'cosim run SYSTEM.ssp'. Needs the export extra: pip install "cosim[export]".""",
              ("cosim ssp export ex/amb_liftoff_pid.toml --out liftoff.ssp",
               "cosim ssp export ex/amb_liftoff_pid.toml --out liftoff3.ssp --fmi 3"))
    ssub = sp.add_subparsers(dest="ssp_command", required=True, metavar="SSP_COMMAND")
    se = _add(ssub, "export", "write the scenario's FMUs, connections, units, parameters and "
              "experiment as an .ssp", """
        Export the scenario's system (scenarios with events, per-slave steps, variable maps or
        data files are refused with the reason).""",
              ("cosim ssp export ex/amb_liftoff_pid.toml --out liftoff.ssp",))
    se.add_argument("scenario", help="scenario TOML file")
    se.add_argument("--out", required=True, metavar="FILE", help="the .ssp file to write")
    se.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=_SET_HELP)
    se.add_argument("--fmi", choices=["2", "3"], default="2",
                    help="FMI version of the packaged plants and controllers (default 2)")
    se.set_defaults(func=_ssp_export)

    bt = _add(sub, "batch", "run a CSV batch of scenarios", """
        Run every row of a batch CSV (columns run_id, scenario, then one column per --set key;
        an empty cell keeps the scenario's value) on local processes or a Dask cluster. A row
        that fails or crashes never stops the others. Interrupted (Ctrl-C, kill), the same
        command resumes: rows already finished with the same inputs are not recomputed.""",
              ("cosim batch ex/paper.csv",
               "cosim batch ex/maglev_fig2.csv --workers 2 --timeout 60",
               "cosim batch ex/paper.csv --scheduler tcp://10.0.0.5:8786   (needs cosim[dask])"))
    bt.add_argument("csv", help="batch CSV file")
    bt.add_argument("--out", metavar="DIR", help="output folder (default reports/<csv name>)")
    bt.add_argument("--workers", type=int, metavar="N",
                    help="rows at the same time (default: one per core)")
    bt.add_argument("--scheduler", metavar="ADDRESS",
                    help="dask.distributed scheduler address, or 'local' for a local Dask "
                         "cluster (needs cosim[dask])")
    bt.add_argument("--timeout", type=float, metavar="S",
                    help="per-row limit in seconds; a row over it is killed and marked timeout")
    bt.add_argument("--rerun", action="store_true", help="recompute rows already done")
    bt.add_argument("--no-report", action="store_true", help="skip the HTML report")
    bt.add_argument("--allow-module", action="append", default=[], metavar="PREFIX",
                    help="let python cells name classes under PREFIX (besides cosim)")
    bt.set_defaults(func=_batch)

    rp = _add(sub, "report", "write the HTML report of a run or batch folder", """
        (Re)write the HTML report of a run folder or a batch folder and print the path of its
        index.html (a batch's report puts our numbers beside the papers').""",
              ("cosim report reports/paper", "cosim report reports/amb_liftoff_pid"))
    rp.add_argument("dir", help="run folder or batch folder")
    rp.set_defaults(func=_report)

    xp = _add(sub, "export", "write a run's time series as CSV, .mat or parquet", """
        Write the recorded time series of a run folder (SI units, a time column in s) as CSV,
        MATLAB .mat or parquet, all variables or the ones named.""",
              ("cosim export reports/amb_liftoff_pid --format csv",
               "cosim export reports/amb_liftoff_pid --format mat --variables plant.x plant.i_x "
               "--out liftoff.mat"))
    xp.add_argument("run", help="run folder")
    xp.add_argument("--format", required=True, choices=["csv", "mat", "parquet"],
                    help="file format")
    xp.add_argument("--variables", nargs="+", metavar="NAME",
                    help="recorded slave.variable names (default: all)")
    xp.add_argument("--out", metavar="FILE",
                    help="output file (default: timeseries.<format> in the run folder)")
    xp.set_defaults(func=_export)

    pl = _add(sub, "plot", "plot recorded variables of a run against time", """
        Plot recorded variables of a run folder against time into one PNG or SVG figure, in
        display units (mm, um, A, r/min).""",
              ("cosim plot reports/amb_liftoff_pid plant.x plant.y --out liftoff.png",))
    pl.add_argument("run", help="run folder")
    pl.add_argument("variables", nargs="+", metavar="VAR", help="recorded slave.variable names")
    pl.add_argument("--out", required=True, metavar="FILE", help="output file, .png or .svg")
    pl.set_defaults(func=_plot)

    d = _add(sub, "design", "controller design procedures", """
        Controller design procedures of the papers.""",
             ("cosim design vssvs --paper", "cosim design vssvs --plant amb3dof --axis z",
              "cosim design five-axis --zone A --omega 0,3000"))
    dsub = d.add_subparsers(dest="design_command", required=True, metavar="DESIGN_COMMAND")
    v = _add(dsub, "vssvs", "VSSVS design (paper 002, steps 1-4, eqs 27-31)", """
        The variable saturation soft variable structure design of paper 002 (steps 1-4,
        eqs 27-31), on the paper's normalised model (eqs 33-34) or on the linearisation of a
        plant FMU.""",
             ("cosim design vssvs --paper", "cosim design vssvs --paper --set u0=2",
              "cosim design vssvs --plant amb3dof --axis z --set x0=0"))
    v.add_argument("--paper", action="store_true", help="the paper's normalised model, eqs 33-34")
    v.add_argument("--plant", metavar="NAME", help="plant FMU to linearise (name or path)")
    v.add_argument("--axis", default="x", choices=["x", "y", "z"], help="bearing axis (default x)")
    v.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="u0 (A), k1=a,b, k2=a,b, Q0=q11,q22; with --plant also operating point "
                        "and FMU parameters, repeatable")
    v.add_argument("--map", action="append", default=[], metavar="OURS=THEIRS",
                   help="variable map of a third-party plant (our name=theirs): linearised from "
                        "its motion, repeatable")
    v.set_defaults(func=_design)
    fa = _add(dsub, "five-axis", "five-axis PID of flywheel5dof against the ISO 14839-3 zones", """
        Gains of the flywheel's five-axis PID by pole placement, and each axis's predicted peak
        sensitivity and ISO 14839-3 zone on the sampled loop of the FMU's linearisation at the
        given spin speeds; with --zone and no --bandwidth, the stiffest bandwidth meeting the
        zone. --out writes the gains as a scenario table (.toml) or a batch row (.csv).""",
              ("cosim design five-axis --bandwidth 800 --zeta 1",
               "cosim design five-axis --zone A --omega 0,3000 --set cross_gain=1",
               "cosim design five-axis --bandwidth 1500 --zeta 0.5 --out gains.csv "
               "--scenario scenarios/flywheel_sensitivity_rest.toml"))
    fa.add_argument("--plant", default="flywheel5dof", help="plant name or .fmu path")
    fa.add_argument("--omega", default="0", help="spin speeds (rad/s, comma-separated)")
    fa.add_argument("--bandwidth", type=float, help="closed-loop bandwidth of the pole placement "
                                                    "(rad/s; default 1200, or searched with --zone)")
    fa.add_argument("--zeta", type=float, default=0.7, help="damping of the placed pair")
    fa.add_argument("--integral-ratio", type=float, default=0.1,
                    help="integral pole over the bandwidth")
    fa.add_argument("--zone", choices=["A", "B", "C", "D"], help="target ISO 14839-3 zone")
    fa.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="law parameter (cross_gain, tau_d, sample_period ..., SI), repeatable")
    fa.add_argument("--plant-set", action="append", default=[], metavar="KEY=VALUE",
                    help="FMU parameter of the linearisation (SI), repeatable")
    fa.add_argument("--out", metavar="FILE", help=".toml scenario table or .csv batch row "
                                                  "(appended to an existing batch)")
    fa.add_argument("--scenario", metavar="TOML", help="with --out .csv: the row's scenario")
    fa.add_argument("--run-id", help="with --out .csv: the row's run_id")
    fa.set_defaults(func=_design_five_axis)

    ln = _add(sub, "linearize", "linearise a plant FMU around an operating point", """
        Linearise a plant FMU around an operating point: force-displacement and force-current
        coefficients and the state-space matrices of one axis.""",
              ("cosim linearize amb3dof", "cosim linearize amb3dof --axis z --set z0='0.05 mm'",
               "cosim linearize flywheel5dof --omega 0,1000,3000 --cross-gain 1"))
    ln.add_argument("fmu", help="plant name or .fmu path")
    ln.add_argument("--axis", default="x", choices=["x", "y", "z"], help="bearing axis (default x)")
    ln.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="operating point (x0, y0, z0) or FMU parameter, repeatable")
    ln.add_argument("--map", action="append", default=[], metavar="OURS=THEIRS",
                    help="variable map of a third-party plant (our name=theirs): linearised from "
                         "its motion, repeatable")
    ln.add_argument("--omega", help="flywheel5dof: spin speeds (rad/s, comma-separated): closed-loop "
                                    "poles, margins, sensitivity and a Campbell table")
    ln.add_argument("--cross-gain", type=float, default=0.0,
                    help="flywheel5dof: fraction of the gyroscopic moment the controller cancels")
    ln.set_defaults(func=_linearize)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run one command. A user error is one ``cosim: error: ...`` line and a non-zero exit;
    ``--debug`` (anywhere on the line) shows the traceback instead."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [x for x in argv if x != "--debug"]
    args = parser().parse_args(argv)
    if args.func is _batch and not args.scheduler:
        # The rows' fork server loads the simulator (1.5-2 s) on another core while this
        # process imports it and reads the batch (cosim.batch.preload).
        from cosim.batch.preload import start_fork_server
        start_fork_server(report=not args.no_report)
    from cosim.fmu_archive import remove_stale_extractions
    remove_stale_extractions()
    try:
        status = args.func(args) or 0
        sys.stdout.flush()  # a closed pipe shows here, not at interpreter exit
        return status
    except CosimError as exc:
        if debug:
            raise
        print(f"cosim: error: {exc}", file=sys.stderr)
        return EXIT_INTERRUPTED if isinstance(exc, Interrupted) else 2
    except BrokenPipeError:
        # The reader left (| head): end quietly; stdout goes to /dev/null so that the
        # interpreter's own flush at exit does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        if debug:
            raise
        print("cosim: error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug or an OS error: one line, the traceback with --debug
        if debug:
            raise
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        text = getattr(exc, "strerror", None) or str(exc)
        print(f"cosim: error: {type(exc).__name__}: {text}{where} "
              "(run with --debug for the traceback)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
