"""Compile the C plants in ``fmus/<name>/`` into FMI 2.0 FMUs (Co-Simulation + Model Exchange).

The variable table in each plant's ``model.c`` is the single source of truth: the shared
library is compiled first, its exported ``cosim_model_json()`` is read through ctypes (in a
child process, so the builder never keeps a plant loaded) and ``modelDescription.xml`` is
written from it. FMUs are cached under ``$COSIM_CACHE_DIR`` (default ``~/.cache/cosim/fmus``)
keyed by a hash of every source involved, so an edit always rebuilds and no edit never does.

Example
-------
>>> from cosim.fmu_build import build_fmu, format_fmu_info
>>> path = build_fmu("hybrid_maglev")          # doctest: +SKIP
>>> print(format_fmu_info(path))               # doctest: +SKIP
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from cosim.errors import CosimError
from cosim.package_data import fmu_sources

__all__ = ["build_fmu", "build_all", "format_fmu_info", "plant_names",
           "source_root", "cache_dir", "read_model_json"]

#: Bumped when the generated XML or the compile flags change in a way the file hash misses.
BUILD_SCRIPT_VERSION = "1"

#: fmus/ of the checkout, or its copy inside an installed wheel (cosim.package_data).
_REPO_FMUS = fmu_sources()

#: SI base-unit exponents (kg, m, s, A, rad) of every unit a plant may use, and the display
#: units offered for it as name -> factor, with FMI 2.0 semantics value_display = factor*value.
_UNITS: dict[str, tuple[dict[str, int], dict[str, float]]] = {
    "m": ({"m": 1}, {"mm": 1e3, "um": 1e6}),
    "m/s": ({"m": 1, "s": -1}, {"mm/s": 1e3}),
    "m/s2": ({"m": 1, "s": -2}, {}),
    "m2": ({"m": 2}, {"mm2": 1e6}),
    "rad": ({"rad": 1}, {"deg": 180.0 / math.pi}),
    "rad/s": ({"rad": 1, "s": -1}, {"r/min": 60.0 / (2.0 * math.pi)}),
    "rad/s2": ({"rad": 1, "s": -2}, {}),
    "kg": ({"kg": 1}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {}),
    "N/m": ({"kg": 1, "s": -2}, {}),
    "N.s/m": ({"kg": 1, "s": -1}, {}),
    "N/A": ({"kg": 1, "m": 1, "s": -2, "A": -1}, {}),
    "A": ({"A": 1}, {"mA": 1e3}),
    "A/s": ({"A": 1, "s": -1}, {}),
    "A/m": ({"A": 1, "m": -1}, {"kA/m": 1e-3}),
    "A2": ({"A": 2}, {}),
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, {}),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, {}),
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, {}),
    "T": ({"kg": 1, "s": -2, "A": -1}, {}),
    "Wb": ({"kg": 1, "m": 2, "s": -2, "A": -1}, {}),
    "W": ({"kg": 1, "m": 2, "s": -3}, {}),
    "s": ({"s": 1}, {"ms": 1e3}),
    "Hz": ({"s": -1}, {"kHz": 1e-3}),
}
_DIMENSIONLESS = {"", "1"}
_SOLVER_VR_BASE = 1_000_000          # COSIM_VR_SOLVER_BASE in fmus/include/model.h
_SOLVER_NAMES = {"rtol", "atol", "max_substeps", "n_rhs", "n_substeps", "n_rejected",
                 "solver_scheme"}


def source_root(root: str | os.PathLike | None = None) -> Path:
    """Folder holding ``src/``, ``include/`` and one folder per plant.

    ``root`` if given, else ``$COSIM_FMU_SOURCES``, else the repository's ``fmus/``.
    """
    if root is None:
        root = os.environ.get("COSIM_FMU_SOURCES") or _REPO_FMUS
    return Path(root).resolve()


def cache_dir() -> Path:
    """Cache of built FMUs: ``$COSIM_CACHE_DIR`` or ``~/.cache/cosim/fmus``."""
    env = os.environ.get("COSIM_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "cosim" / "fmus"


def plant_names(root: str | os.PathLike | None = None) -> list[str]:
    """Names of the plant folders (those with a ``model.c``), sorted."""
    base = source_root(root)
    return sorted(p.parent.name for p in base.glob("*/model.c")
                  if p.parent.name not in {"src", "include"})


def _fmi_headers() -> Path:
    import fmpy
    path = Path(fmpy.__file__).parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise CosimError(f"FMI 2.0 headers not found in the installed fmpy ({path}); "
                         "reinstall fmpy (pip install --force-reinstall fmpy)")
    return path


def _source_files(base: Path, name: str) -> list[Path]:
    files = []
    for folder in (base / name, base / "src", base / "include", base / "common"):
        files += [p for p in folder.rglob("*") if p.is_file() and p.suffix in {".c", ".h", ".md"}]
    return sorted(files)


def _source_hash(base: Path, name: str) -> str:
    import fmpy
    h = hashlib.sha256()
    h.update(f"cosim-fmu-build {BUILD_SCRIPT_VERSION} fmpy {fmpy.__version__}\n".encode())
    h.update(Path(__file__).read_bytes())
    for p in _source_files(base, name):
        h.update(str(p.relative_to(base)).encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()


def _guid(digest: str) -> str:
    d = digest[:32]
    return "{%s-%s-%s-%s-%s}" % (d[:8], d[8:12], d[12:16], d[16:20], d[20:32])


def _compiler() -> str:
    cc = os.environ.get("CC") or "gcc"
    path = shutil.which(cc)
    if path is None:
        raise CosimError(f"C compiler {cc!r} not found on PATH: building FMUs needs gcc "
                         "(apt-get install gcc) or set CC to a C99 compiler")
    return path


#: The FMI 3.0 layer translates to the FMI 2.0 one, compiled under prefixed names (fmus/src/).
_FMI3_ONLY = {"fmi3_layer.c"}


def _compile(base: Path, name: str, guid: str, out: Path, fmi_version: str = "2") -> None:
    model_dir = base / name
    # common/: physics units shared between plants (e.g. the PM-biased bearing circuit).
    sources = ([model_dir / "model.c"]
               + sorted(p for p in (base / "src").glob("*.c")
                        if fmi_version == "3" or p.name not in _FMI3_ONLY)
               + sorted((base / "common").glob("*.c")))
    prefix = ["-include", str(base / "src" / "fmi2_prefix.h")] if fmi_version == "3" else []
    cmd = [_compiler(), "-std=c99", "-O3", "-fPIC", "-shared", "-Wall", "-Wextra",
           "-Wno-missing-field-initializers", "-Wl,-Bsymbolic", f"-DMODEL_GUID=\"{guid}\"", *prefix,
           f"-I{model_dir}", f"-I{base / 'include'}", f"-I{base / 'src'}", f"-I{base / 'common'}", f"-I{_fmi_headers()}",
           "-o", str(out), *map(str, sources), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"compiling FMU {name!r} ({model_dir}) failed:\n{proc.stderr.strip()}")


def read_model_json(shared_library: str | os.PathLike) -> dict:
    """Self-description exported by a built plant library (``cosim_model_json()``).

    Read in a child process so this process never keeps the library loaded.
    """
    code = ("import ctypes, sys\n"
            "f = ctypes.CDLL(sys.argv[1]).cosim_model_json\n"
            "f.restype = ctypes.c_char_p\n"
            "sys.stdout.write(f().decode('utf-8'))\n")
    proc = subprocess.run([sys.executable, "-c", code, str(shared_library)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise CosimError(f"reading the variable table of {shared_library} failed:\n{proc.stderr}")
    return json.loads(proc.stdout)


def _check_table(name: str, desc: dict) -> None:
    seen_names, seen_vrs = {}, {}
    states, ders = set(), set()
    for v in desc["variables"]:
        where = f"FMU {name!r}: variable {v['name']!r}"
        if v["name"] in seen_names:
            raise CosimError(f"{where}: name used twice in the variable table")
        if v["vr"] in seen_vrs:
            raise CosimError(f"{where}: value reference {v['vr']} already used by "
                             f"{seen_vrs[v['vr']]!r}")
        if v["vr"] >= _SOLVER_VR_BASE and v["name"] not in _SOLVER_NAMES:
            raise CosimError(f"{where}: value reference {v['vr']} is reserved (>= "
                             f"{_SOLVER_VR_BASE}, the shared layer's solver parameters)")
        seen_names[v["name"]] = seen_vrs[v["vr"]] = v["name"]
        unit = v["unit"]
        if unit not in _DIMENSIONLESS and unit not in _UNITS:
            raise CosimError(f"{where}: unknown unit {unit!r}; known: {sorted(_UNITS)} "
                             "(add it to _UNITS in cosim/fmu_build.py)")
        if v["display_unit"] and v["display_unit"] not in _UNITS.get(unit, ({}, {}))[1]:
            raise CosimError(f"{where}: display unit {v['display_unit']!r} is not defined for "
                             f"unit {unit!r}")
        if v["state"] >= 0:
            states.add(v["state"])
        if v["derivative"] >= 0:
            ders.add(v["derivative"])
    expected = set(range(desc["n_states"]))
    if states != expected or ders != expected:
        raise CosimError(f"FMU {name!r}: N_STATES = {desc['n_states']} but the table marks states "
                         f"{sorted(states)} and derivatives {sorted(ders)}")


def _fmt(x: float) -> str:
    return repr(float(x))


def unit_definitions_xml(units) -> list[str]:
    """``<UnitDefinitions>`` lines (FMI 2.0 and 3.0 alike) for the dimensioned ``units`` among
    the given names, with their SI base exponents and display units; none if all are
    dimensionless."""
    from xml.sax.saxutils import quoteattr  # here: it imports urllib (11 ms a process)
    used = sorted(set(units) - set(_DIMENSIONLESS))
    if not used:
        return []
    out = ["  <UnitDefinitions>"]
    for unit in used:
        base, displays = _UNITS[unit]
        exps = " ".join(f'{k}="{e}"' for k, e in base.items())
        out.append(f"    <Unit name={quoteattr(unit)}>")
        out.append(f"      <BaseUnit {exps}/>")
        for dname, factor in displays.items():
            out.append(f"      <DisplayUnit name={quoteattr(dname)} factor=\"{_fmt(factor)}\"/>")
        out.append("    </Unit>")
    return out + ["  </UnitDefinitions>"]


def log_categories_xml(categories) -> list[str]:
    """``<LogCategories>`` lines (FMI 2.0 and 3.0 alike) of the C table's categories."""
    from xml.sax.saxutils import quoteattr
    if not categories:
        return []
    return (["  <LogCategories>"]
            + [f'    <Category name={quoteattr(c["name"])} description={quoteattr(c["description"])}/>'
               for c in categories]
            + ["  </LogCategories>"])


def model_description_xml(desc: dict) -> str:
    """modelDescription.xml (FMI 2.0, ME + CS) from a plant's self-description."""
    from xml.sax.saxutils import quoteattr
    variables = desc["variables"]
    index = {v["name"]: k + 1 for k, v in enumerate(variables)}
    state_name = {v["state"]: v["name"] for v in variables if v["state"] >= 0}
    ident = desc["model_identifier"]
    caps = ('canGetAndSetFMUstate="true" canSerializeFMUstate="true" '
            'providesDirectionalDerivative="false"')
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<fmiModelDescription fmiVersion="2.0" modelName={quoteattr(desc["model_name"])} '
           f'guid={quoteattr(desc["guid"])} description={quoteattr(desc["description"])} '
           f'generationTool="cosim.fmu_build {BUILD_SCRIPT_VERSION}" '
           f'variableNamingConvention="structured" '
           f'numberOfEventIndicators="{desc["n_event_indicators"]}">',
           f'  <ModelExchange modelIdentifier="{ident}" completedIntegratorStepNotNeeded="false" '
           f'{caps}/>',
           f'  <CoSimulation modelIdentifier="{ident}" canHandleVariableCommunicationStepSize="true" '
           f'{caps}/>']
    out += unit_definitions_xml({v["unit"] for v in variables})
    out += log_categories_xml(desc.get("log_categories", []))
    de = desc["default_experiment"]
    out.append(f'  <DefaultExperiment startTime="{_fmt(de["start"])}" stopTime="{_fmt(de["stop"])}" '
               f'stepSize="{_fmt(de["step"])}"/>')
    out.append("  <ModelVariables>")
    for k, v in enumerate(variables, start=1):
        attrs = (f'name={quoteattr(v["name"])} valueReference="{v["vr"]}" '
                 f'causality="{v["causality"]}" variability="{v["variability"]}"')
        if v["initial"]:
            attrs += f' initial="{v["initial"]}"'
        attrs += f' description={quoteattr(v["description"])}'
        inner = ""
        if v["type"] == "Real" and v["unit"] not in _DIMENSIONLESS:
            inner += f' unit={quoteattr(v["unit"])}'
            if v["display_unit"]:
                inner += f' displayUnit={quoteattr(v["display_unit"])}'
        if v["initial"] != "calculated":
            start = v["start"] if v["type"] == "Real" else int(v["start"])
            inner += f' start="{_fmt(start) if v["type"] == "Real" else start}"'
        if v["state"] >= 0 and v["nominal"] > 0:
            inner += f' nominal="{_fmt(v["nominal"])}"'
        if v["derivative"] >= 0:
            inner += f' derivative="{index[state_name[v["derivative"]]]}"'
        out.append(f"    <ScalarVariable {attrs}>  <!-- index {k} -->")
        out.append(f"      <{v['type']}{inner}/>")
        out.append("    </ScalarVariable>")
    out.append("  </ModelVariables>")

    outputs = [index[v["name"]] for v in variables if v["causality"] == "output"]
    ders = sorted((v["derivative"], index[v["name"]]) for v in variables if v["derivative"] >= 0)
    state_index = {index[state_name[s]] for s in state_name}
    der_index = {i for _, i in ders}
    initial = sorted(
        index[v["name"]] for v in variables
        if (v["causality"] == "output" and v["initial"] in {"approx", "calculated"})
        or v["causality"] == "calculatedParameter"
        or ((index[v["name"]] in state_index or index[v["name"]] in der_index)
            and v["initial"] in {"approx", "calculated"}))
    out.append("  <ModelStructure>")
    for tag, items in (("Outputs", outputs), ("Derivatives", [i for _, i in ders]),
                       ("InitialUnknowns", initial)):
        if items:
            out.append(f"    <{tag}>")
            out += [f'      <Unknown index="{i}"/>' for i in items]
            out.append(f"    </{tag}>")
    out.append("  </ModelStructure>")
    out.append("</fmiModelDescription>")
    return "\n".join(out) + "\n"


#: Timestamp of every archive entry (the earliest a zip can hold): an FMU's bytes depend on its
#: sources only, so a rebuild gives the same sha256 and recorded hashes stay reproducible.
_ZIP_EPOCH = (1980, 1, 1, 0, 0, 0)


def write_reproducible_zip(path: Path, entries: dict[str, bytes]) -> None:
    """Write ``entries`` (archive name -> bytes) as a deflated zip whose bytes depend on the
    entries only: names sorted, fixed timestamp, fixed permissions (0644), no extra fields."""
    with zipfile.ZipFile(path, "w") as zf:
        for arcname in sorted(entries):
            info = zipfile.ZipInfo(arcname, date_time=_ZIP_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # Unix, so external_attr means a file mode
            info.external_attr = 0o100644 << 16
            zf.writestr(info, entries[arcname], compresslevel=9)


def build_fmu(name: str, force: bool = False, root: str | os.PathLike | None = None,
              fmi_version: str = "2") -> Path:
    """Compile ``fmus/<name>`` into a cached FMI 2.0 (or 3.0) FMU and return its path.

    Parameters
    ----------
    name : str
        Plant folder under the source root (e.g. ``"hybrid_maglev"``).
    force : bool
        Rebuild even if a cached FMU with the same source hash exists.
    root : path, optional
        Source root (default: ``$COSIM_FMU_SOURCES`` or the repository's ``fmus/``).
    fmi_version : {"2", "3"}
        FMI 2.0 (``fmi2_layer.c``) or FMI 3.0 (``fmi3_layer.c`` on top of it); both
        Co-Simulation and Model Exchange, from the same ``model.c``.

    Returns
    -------
    Path
        ``<cache>/<name>-<hash>.fmu`` (``<name>-fmi3-<hash>.fmu`` for FMI 3.0); unchanged sources return the same file untouched.

    Raises
    ------
    CosimError
        Unknown plant (with the closest names), missing gcc, compile error, bad table.
    """
    from cosim.names import unknown

    base = source_root(root)
    if not base.is_dir():
        raise CosimError(f"plant sources not found: {base} does not exist (reinstall cosim, or "
                         "set COSIM_FMU_SOURCES to a copy of its fmus/ folder)")
    if not (base / name / "model.c").is_file():
        raise CosimError(unknown("plant", name, str(base), plant_names(base)))
    if fmi_version not in ("2", "3"):
        raise CosimError(f"fmi_version must be '2' or '3', got {fmi_version!r}")
    digest = _source_hash(base, name)
    cache = cache_dir()
    target = cache / (f"{name}-{digest[:20]}.fmu" if fmi_version == "2"
                      else f"{name}-fmi3-{digest[:20]}.fmu")
    if target.is_file() and not force:
        return target
    cache.mkdir(parents=True, exist_ok=True)
    guid = _guid(digest)
    with tempfile.TemporaryDirectory(prefix=f".build-{name}-", dir=cache) as tmp:
        tmp = Path(tmp)
        lib = tmp / f"{name}.so"
        _compile(base, name, guid, lib, fmi_version)
        desc = read_model_json(lib)
        if desc["model_identifier"] != name:
            raise CosimError(f"FMU {name!r}: config.h says MODEL_IDENTIFIER "
                             f"{desc['model_identifier']}, expected the folder name {name}")
        _check_table(name, desc)
        partial = tmp / "out.fmu"
        if fmi_version == "2":
            xml = model_description_xml(desc)
        else:
            from cosim.fmi3_model_description import model_description_xml3
            xml = model_description_xml3(desc, f"cosim.fmu_build {BUILD_SCRIPT_VERSION}")
        # The platform folder is named per standard: FMI 3.0 uses the platform tuple.
        platform = "linux64" if fmi_version == "2" else "x86_64-linux"
        entries = {"modelDescription.xml": xml.encode("utf-8"),
                   f"binaries/{platform}/{name}.so": lib.read_bytes()}
        readme = base / name / "readme.md"
        if readme.is_file():
            entries["documentation/readme.md"] = readme.read_bytes()
        write_reproducible_zip(partial, entries)
        # Atomic publish: a concurrent builder of the same hash writes identical bytes.
        os.replace(partial, target)
    return target


def build_all(force: bool = False, root: str | os.PathLike | None = None,
              fmi_version: str = "2") -> list[Path]:
    """Build every plant folder under the source root; returns the FMU paths in name order."""
    return [build_fmu(n, force=force, root=root, fmi_version=fmi_version)
            for n in plant_names(root)]


def format_fmu_info(path_or_name: str | os.PathLike) -> str:
    """Human-readable table of an FMU's variables (causality, variability, unit, start).

    ``path_or_name`` is a ``.fmu`` file or the name of a plant under ``fmus/``.
    """
    from fmpy import read_model_description

    p = Path(path_or_name)
    if not p.is_file():
        if p.suffix == ".fmu" or os.sep in str(path_or_name):
            raise CosimError(f"FMU file {str(path_or_name)!r} not found")
        p = build_fmu(str(path_or_name))
    from cosim.fmu_archive import check_archive
    check_archive(p)
    try:
        md = read_model_description(str(p))
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for broken XML
        raise CosimError(f"FMU {p.name!r}: cannot read modelDescription.xml: {exc}") from None
    kinds = []
    if md.coSimulation is not None:
        kinds.append("CoSimulation")
    if md.modelExchange is not None:
        kinds.append("ModelExchange")
    de = md.defaultExperiment
    lines = [f"{md.modelName}  (FMI {md.fmiVersion}, {' + '.join(kinds)})  {p}",
             f"  {md.description or ''}".rstrip(),
             f"  GUID {md.guid}; {md.numberOfContinuousStates} states, "
             f"{md.numberOfEventIndicators} event indicators"]
    if de is not None:
        lines.append(f"  default experiment: start {de.startTime} s, stop {de.stopTime} s, "
                     f"step {de.stepSize} s")
    rows = [("name", "vr", "causality", "variability", "unit", "start", "description")]
    for v in md.modelVariables:
        unit = v.unit or (v.declaredType.unit if v.declaredType is not None else "") or ""
        if v.displayUnit:
            unit += f" [{v.displayUnit}]"
        rows.append((v.name, str(v.valueReference), v.causality, v.variability, unit,
                     "" if v.start is None else str(v.start), v.description or ""))
    widths = [max(len(r[k]) for r in rows) for k in range(6)]
    for r in rows:
        lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(r[:6], widths)) + "  " + r[6])
    return "\n".join(lines)
