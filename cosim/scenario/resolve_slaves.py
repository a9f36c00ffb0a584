"""Resolving the ``[slaves]`` of a scenario: each slave's kind, source, step, interface and
parameters, checked against the variables the slave declares."""
from __future__ import annotations

import math
from pathlib import Path

from cosim.errors import CosimError
from cosim.master.system import start_problem
from cosim.names import unknown
from cosim.scenario.build import (_drop_list, _fmu_slave, _is_builtin_name,
                                  _resolved_map)
from cosim.scenario.schema import _GRID_TOL, _NAME, _SLAVE_KEYS
from cosim.slaves.base import Variable
from cosim.slaves.python_class import import_slave_class


def declared_variables(variables: list[Variable]) -> list[dict]:
    """The variables of a slave as the resolved scenario stores them (see
    :class:`cosim.resolved.DeclaredVariable`): name, type, causality, variability, SI unit,
    start and initial."""
    out = []
    for v in variables:
        start = v.start
        if start is not None and not isinstance(start, (bool, int, str)):
            # JSON has no infinity: a non-finite start (an unlimited i_max) is kept as text.
            start = float(start) if math.isfinite(start) else str(float(start))
        out.append({"name": v.name, "type": v.type, "causality": v.causality,
                    "variability": v.variability, "unit": v.unit, "start": start,
                    "initial": v.initial})
    return out


class SlaveResolution:
    """The slave half of the resolver (mixed into ``cosim.scenario.resolve._Resolver``)."""

    def slave(self, sname: str, spec, experiment: dict) -> dict:
        if not _NAME.match(sname):
            self.fail(f"slave name {sname!r} must be an identifier (letters, digits, _)")
        if not isinstance(spec, dict):
            self.fail(f"[slaves.{sname}] must be a table")
        before = spec.pop("_swapped", None)
        swapped = before is not None
        for key in spec:
            if key not in _SLAVE_KEYS:
                self.fail(unknown("key", key, f"[slaves.{sname}]", _SLAVE_KEYS))
        kinds = [k for k in ("fmu", "python") if k in spec]
        if len(kinds) != 1:
            self.fail(f"[slaves.{sname}] needs exactly one of 'fmu' or 'python'")
        out: dict = {"kind": kinds[0]}
        mapping = spec.get("map", {})
        if not isinstance(mapping, dict):
            self.fail(f"[slaves.{sname}] map must be a table of our name = \"their name\"")
        for key in ("map", "rtol", "interface"):
            if key in spec and "fmu" not in spec:
                self.fail(f"[slaves.{sname}] {key} applies to an 'fmu' slave only")
        drops = self.drops[sname] = _drop_list(spec.get("drop", []),
                                               f"{self.where}: [slaves.{sname}] drop")
        ports = None
        if swapped:
            from cosim.interop.mapping import ports_of
            from cosim.interop.swap import label
            old = self.spec_variables(sname, before)   # (and its String outputs)
            ports = self.ports[sname] = ports_of(old, self.string_outputs.pop(sname, {}))
            out["swapped_from"] = label(before)
        if "fmu" in spec:
            fmu_path, builtin = self.fmu_path(sname, spec["fmu"])
            out.update(fmu=str(fmu_path), builtin=builtin)
            if "rtol" in spec:
                out["rtol"] = self.rtol(spec["rtol"], f"[slaves.{sname}] rtol")
            if "interface" in spec:
                out["interface"] = self.interface(sname, spec["interface"], fmu_path)
            if mapping:
                out["map"] = _resolved_map(mapping, ports, f"{self.where}: slave {sname!r}")
            fmu_slave = _fmu_slave(fmu_path, out.get("map", {}),
                                   f"{self.where}: slave {sname!r}", ports, out.get("interface"),
                                   self.model_description(fmu_path))
            variables = fmu_slave.variables
            out.update(guid=fmu_slave.guid, fmi_version=fmu_slave.fmi_version)
            self.unsupported[sname] = dict(getattr(fmu_slave, "unsupported", {}))
            self.string_outputs[sname] = dict(getattr(fmu_slave, "string_outputs", {}))
            self.interfaces[sname] = getattr(fmu_slave, "interface", "coSimulation")
            self.arrays[sname] = dict(getattr(fmu_slave, "arrays", {}))
        else:
            out["python"] = spec["python"]
            if "file" in spec:
                out["file"] = str(self.data_file(sname, spec["file"]))
            variables = self.python_variables(sname, spec["python"])
        self.variables[sname] = variables
        if swapped:
            from cosim.interop.swap import label
            self.swapped[sname] = label(out)
        for name in drops:
            if any(v.name == name for v in variables):
                self.fail(f"[slaves.{sname}] drop names {name!r}, which the slave has; "
                          "drop only what it lacks")
        if drops:
            out["drop"] = list(drops)
        params_raw = spec.get("parameters", {})
        if not isinstance(params_raw, dict):
            self.fail(f"[slaves.{sname}.parameters] must be a table")
        # Inputs may be given here too: their initial value (e.g. omega at t0); and the start
        # values of outputs and states that FMI lets a master set (initial exact or approx).
        declared = {v.name: v for v in variables if v.settable_start}
        params, dropped = {}, []
        for pname, value in params_raw.items():
            pname = str(pname)
            if pname in self.unsupported.get(sname, {}):
                self.fail(f"slave {sname!r} parameter {pname!r} is "
                          f"{self.unsupported[sname][pname]}")
            fixed = next((v for v in variables if v.name == pname), None)
            if pname not in declared and fixed is not None:
                self.fail(f"slave {sname!r}: {start_problem(fixed)}")
            if pname not in declared:
                if pname in drops:
                    dropped.append(pname)
                    continue
                if swapped:
                    from cosim.interop.swap import missing_message
                    self.fail(missing_message(sname, pname, "parameter", self.swapped[sname],
                                              self.candidates(sname, pname),
                                              f" (the scenario sets it to {value!r})"),
                              self.swap_key(sname))
                self.fail(unknown("parameter", pname, f"slave {sname!r}", declared))
            self.known_unit(sname, declared[pname], f"slave {sname!r} parameter {pname!r}")
            params[pname] = self.typed_value(declared[pname], value,
                                             f"slave {sname!r} parameter {pname!r}")
        if "seed" in declared and "seed" not in params:
            params["seed"] = float(experiment["seed"])
            self.seeded.add(sname)
        out["parameters"] = params
        if dropped:
            # Visible in run.json: the swapped-in slave does not have these parameters.
            out["dropped_parameters"] = sorted(dropped)
        if "step" in spec and "sample_period" in spec:
            self.fail(f"[slaves.{sname}] gives both 'step' and 'sample_period'; keep one")
        own = spec.get("step", spec.get("sample_period"))
        out["step"] = None if own is None else self.quantity(own, "s", f"slave {sname!r} step")
        out["decimation"] = self.decimation(sname, out["step"], experiment["step"])
        if "sample_period" in spec and "sample_period" in declared \
                and "sample_period" not in params_raw:
            # A controller that samples on its own clock is told the same period.
            params["sample_period"] = out["step"]
        out["variables"] = declared_variables(variables)
        return out

    def decimation(self, sname: str, own: float | None, base: float) -> int:
        """Base steps per step of slave ``sname`` (1 without an own step)."""
        return 1 if own is None else self.base_steps(own, base, f"slave {sname!r} step")

    def base_steps(self, period: float, base: float, what: str) -> int:
        """``period`` (s) as a whole number of base steps ``base`` (s)."""
        if period <= 0 or period / base > 1e9:
            self.fail(f"{what} must be > 0 s and at most 1e9 base steps, got {period:g} s")
        n = round(period / base)
        if n < 1 or abs(n * base - period) > _GRID_TOL * period:
            self.fail(f"{what} {period:g} s is not a multiple of the base step {base:g} s")
        return int(n)

    def interface(self, sname: str, value, fmu_path: Path) -> str:
        """``interface = "cs"`` (Co-Simulation, the FMU steps itself) or ``"me"`` (Model
        Exchange, integrated by the master with CVODE); the FMU must offer it."""
        from cosim.slaves.fmu_slave import interface_problem
        if value not in ("cs", "me"):
            self.fail(f"[slaves.{sname}] interface must be \"cs\" or \"me\", got {value!r}")
        problem = interface_problem(fmu_path, value, self.model_description(fmu_path))
        if problem:
            self.fail(f"slave {sname!r}: {problem}")
        return value

    def model_description(self, fmu_path: Path):
        """The FMU's modelDescription.xml, read once per resolution (or per file version
        inside :func:`cosim.scenario.resolve.shared_reads`); None if it cannot be read:
        opening the FMU then reports why, naming the slave."""
        path = str(Path(fmu_path).resolve())
        try:
            st = Path(path).stat()
            key = (path, st.st_size, st.st_mtime_ns)
        except OSError:
            key = (path, None, None)
        if key not in self.model_descriptions:
            from cosim.fmu_archive import check_archive, read_model_description
            try:
                check_archive(Path(path))
                self.model_descriptions[key] = read_model_description(path)
            except Exception:  # noqa: BLE001 - reported by FmuSlave with the slave's name
                self.model_descriptions[key] = None
        return self.model_descriptions[key]

    def candidates(self, sname: str, vname: str) -> list[str]:
        """Names of the swapped-in slave that could stand for our ``vname``."""
        from cosim.interop.swap import candidates
        return candidates(self.ports.get(sname, {}).get(vname), self.variables[sname])

    def spec_variables(self, sname: str, spec: dict) -> list[Variable]:
        """Variables of the slave a raw spec describes (the one a swap replaces); its String
        outputs go to ``self.string_outputs[sname]``."""
        spec = self.spec_paths(sname, spec)
        if spec.get("fmu"):
            slave = _fmu_slave(Path(spec["fmu"]), spec.get("map", {}),
                               f"{self.where}: slave {sname!r}",
                               model_description=self.model_description(Path(spec["fmu"])))
            self.string_outputs[sname] = dict(getattr(slave, "string_outputs", {}))
            return slave.variables
        return self.python_variables(sname, spec["python"])

    def spec_paths(self, sname: str, spec: dict) -> dict:
        if spec.get("fmu") and "_fmu_path" not in spec:
            spec["_fmu_path"] = str(self.fmu_path(sname, spec["fmu"])[0])
        return {**spec, "fmu": spec["_fmu_path"]} if spec.get("fmu") else spec

    def rtol(self, value, what: str) -> float:
        """CVODE's relative tolerance for a Model-Exchange FMU: a number in (0, 1)."""
        try:
            rtol = math.nan if isinstance(value, bool) else float(value)
        except (TypeError, ValueError):
            rtol = math.nan
        if not 0 < rtol < 1:
            self.fail(f"{what}: expected a number in (0, 1), got {value!r}")
        return rtol

    def fmu_path(self, sname: str, value) -> tuple[Path, str | None]:
        if not isinstance(value, str) or not value.strip():
            self.fail(f"slave {sname!r}: 'fmu' must be a built-in plant name or a .fmu path")
        if _is_builtin_name(value):
            if value not in self.plants:
                from cosim.fmu_build import build_fmu
                try:
                    self.plants[value] = Path(build_fmu(value)).resolve()
                except (CosimError, OSError) as exc:
                    self.fail(f"slave {sname!r}: cannot build plant {value!r}: {exc}")
            return self.plants[value], value
        p = Path(value)
        p = p if p.is_absolute() else (self.base / p)
        try:
            if p.is_file():
                return p.resolve(), None
        except (OSError, ValueError) as exc:  # NUL byte, name too long
            self.fail(f"slave {sname!r}: bad FMU path {value!r}: {exc}")
        self.fail(f"slave {sname!r}: FMU file {str(p)!r} not found")

    def data_file(self, sname: str, value) -> Path:
        """The data file a Python slave reads (``file = "profile.csv"``, relative to the
        scenario), which must exist."""
        if not isinstance(value, str) or not value.strip():
            self.fail(f"[slaves.{sname}] file must be a path, got {value!r}")
        p = Path(value)
        p = p if p.is_absolute() else (self.base / p)
        try:
            if p.is_file():
                return p.resolve()
        except (OSError, ValueError) as exc:
            self.fail(f"slave {sname!r}: bad file path {value!r}: {exc}")
        self.fail(f"slave {sname!r}: file {str(p)!r} not found")

    def python_variables(self, sname: str, target) -> list[Variable]:
        """The variables a Python slave class declares: from the class itself where it can
        tell (:meth:`cosim.slaves.python_slave.PythonSlave.declared_variables`), so the run's
        instance is the only one; a plain ``Slave`` class is constructed with its defaults."""
        cls = import_slave_class(target, f"{self.where}: slave {sname!r}")
        declared = getattr(cls, "declared_variables", None)
        try:
            if declared is not None:
                variables = declared()
                texts = cls.declared_string_outputs()
            else:
                slave = cls()
                variables, texts = slave.variables, getattr(slave, "string_outputs", {})
            # String outputs are not variables (text is not on the bus): kept apart, as an FMU's
            self.string_outputs[sname] = dict(texts)
            return list(variables)
        except CosimError as exc:
            self.fail(f"slave {sname!r}: {target} cannot be created with its defaults: {exc}")
