"""A Scenario as an SSP 1.0 archive (System Structure and Parameterization), and back.

The archive holds `SystemStructure.ssd` and the FMUs under `resources/`. The SSD carries what a
scenario says: components with typed connectors, connections, inline ParameterBindings for every
value the scenario sets, and a DefaultExperiment whose annotations give the communication step
twice: once as libcosim's `com.opensimulationplatform` FixedStepAlgorithm (so `cosim run` and
`CosimExecution.from_ssp_file` need no step argument) and once in our own annotation
`org.antiresonance.cosim`, which also keeps the algorithm and what to record, so that
scenario -> SSP -> scenario is lossless.

libcosim parses the SSD with literal element prefixes ("ssd:", "ssc:", "ssv:", "osp:"), so the
writer must use exactly those prefixes.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlparse

import fmpy.ssp
import tomli_w
from lxml import etree

from .errors import ScenarioError, UserError
from .fmi import ModelFileError, read_model_info

SSD_NAME = "SystemStructure.ssd"
FMU_TYPE = "application/x-fmu-sharedlibrary"
COSIM_ANNOTATION = "org.antiresonance.cosim"
OSP_ANNOTATION = "com.opensimulationplatform"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "ar": "urn:antiresonance-swimmer-cosim:ssp-annotations:1",  # our annotation's elements
}
_SCHEMA_DIR = Path(fmpy.ssp.__file__).parent / "schema"  # the normative SSP 1.0 XSDs that fmpy ships

# FMI 2 causality -> SSP connector kind; other causalities (local, independent) get no connector.
_KIND_OF_CAUSALITY = {"input": "input", "output": "output", "parameter": "parameter",
                      "calculatedParameter": "calculatedParameter"}
_TYPES = ("Real", "Integer", "Boolean", "String")


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# ---------------------------------------------------------------- writing

def write_ssp(scenario, path: str | os.PathLike) -> Path:
    """Write `scenario` as an SSP archive at `path`, atomically: either the whole archive appears
    at `path`, or (on any failure) nothing new does. Returns the path written."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{path}: is a directory, expected an archive file name such as {path / 'system.ssp'}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UserError(f"{path}: cannot write the archive, folder {parent} does not exist")
    resources = _resource_names(scenario)
    ssd = etree.tostring(_ssd_tree(scenario, resources, name=path.stem), xml_declaration=True,
                         encoding="UTF-8", pretty_print=True)
    try:
        fd, tmp_name = tempfile.mkstemp(dir=parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise UserError(f"{path}: cannot write the archive ({exc.strerror})") from None
    try:
        with os.fdopen(fd, "wb") as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(SSD_NAME, ssd)
            for fmu, member in resources.items():
                archive.write(fmu, member)
        os.replace(tmp_name, path)
    except OSError as exc:
        raise UserError(f"{path}: cannot write the archive ({exc.strerror})") from None
    finally:
        if os.path.exists(tmp_name):
            os.unlink(tmp_name)
    return path


def _resource_names(scenario) -> dict[Path, str]:
    """Archive member for each distinct FMU file; same-named different files get a suffix."""
    names: dict[Path, str] = {}
    for component in scenario.components.values():
        fmu = Path(component.fmu)
        if fmu in names:
            continue
        if not fmu.is_file():
            raise UserError(f"component {component.name}: fmu {fmu} does not exist (run `orchestrator build`?)")
        member, n = f"resources/{fmu.name}", 1
        while member in names.values():
            n += 1
            member = f"resources/{fmu.stem}_{n}{fmu.suffix}"
        names[fmu] = member
    return names


def _ssd_tree(scenario, resources: dict[Path, str], name: str) -> etree._Element:
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=NS, name=name, version="1.0",
                         generationTool="antiresonance-swimmer-cosim orchestrator export")
    if getattr(scenario, "description", None):
        root.set("description", scenario.description)
    system = etree.SubElement(root, _q("ssd", "System"), name=name)
    elements = etree.SubElement(system, _q("ssd", "Elements"))
    for component in scenario.components.values():
        elements.append(_component_element(component, resources[Path(component.fmu)]))
    if scenario.connections:
        connections = etree.SubElement(system, _q("ssd", "Connections"))
        for c in scenario.connections:
            etree.SubElement(connections, _q("ssd", "Connection"), startElement=c.source, startConnector=c.output,
                             endElement=c.target, endConnector=c.input)
    root.append(_default_experiment(scenario))
    return root


def _component_element(component, source: str) -> etree._Element:
    try:
        variables = read_model_info(Path(component.fmu)).variables
    except ModelFileError as exc:
        raise UserError(f"component {component.name}: fmu {component.fmu}: {exc}") from None
    element = etree.Element(_q("ssd", "Component"), name=component.name, type=FMU_TYPE, source=source)
    connectors = etree.SubElement(element, _q("ssd", "Connectors"))
    for v in variables.values():
        if v.causality in _KIND_OF_CAUSALITY and v.type in _TYPES:
            connector = etree.SubElement(connectors, _q("ssd", "Connector"), name=v.name,
                                         kind=_KIND_OF_CAUSALITY[v.causality])
            etree.SubElement(connector, _q("ssc", v.type))
    if component.parameters:
        unknown = sorted(set(component.parameters) - set(variables))
        if unknown:
            raise UserError([f"component {component.name}: {component.fmu.name} has no variable {n!r}"
                             for n in unknown])
        bindings = etree.SubElement(element, _q("ssd", "ParameterBindings"))
        values = etree.SubElement(etree.SubElement(bindings, _q("ssd", "ParameterBinding")),
                                  _q("ssd", "ParameterValues"))
        parameter_set = etree.SubElement(values, _q("ssv", "ParameterSet"), version="1.0", name=component.name)
        parameters = etree.SubElement(parameter_set, _q("ssv", "Parameters"))
        for key, value in component.parameters.items():
            kind = variables[key].type
            if kind not in _TYPES:  # an SSP Enumeration value is a name; FMI 2 sets an integer
                raise UserError(f"component {component.name}: {key} is an {kind}, which SSP export does not support")
            parameter = etree.SubElement(parameters, _q("ssv", "Parameter"), name=key)
            etree.SubElement(parameter, _q("ssv", kind), value=_format_value(kind, value))
    return element


def _format_value(kind: str, value: Any) -> str:
    if kind == "Real":
        return repr(float(value))  # repr round-trips a double exactly
    if kind == "Integer":
        return str(int(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(value)


def _default_experiment(scenario) -> etree._Element:
    experiment = scenario.experiment
    element = etree.Element(_q("ssd", "DefaultExperiment"), startTime=repr(float(experiment.start)),
                            stopTime=repr(float(experiment.stop)))
    annotations = etree.SubElement(element, _q("ssd", "Annotations"))
    osp = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
    etree.SubElement(etree.SubElement(osp, _q("osp", "Algorithm")), _q("osp", "FixedStepAlgorithm"),
                     baseStepSize=repr(float(experiment.step)))
    ours = etree.SubElement(annotations, _q("ssc", "Annotation"), type=COSIM_ANNOTATION)
    cosim = etree.SubElement(ours, _q("ar", "CoSimulation"), step=repr(float(experiment.step)),
                             algorithm=experiment.algorithm)
    record = etree.SubElement(cosim, _q("ar", "Record"), all="true" if scenario.record is None else "false")
    if scenario.record_interval is not None:
        record.set("interval", repr(float(scenario.record_interval)))
    for variable in scenario.record or ():
        etree.SubElement(record, _q("ar", "Variable"), name=variable)
    return element


# ---------------------------------------------------------------- reading

def is_ssp(path: str | os.PathLike) -> bool:
    """An `.ssp` archive, an `.ssd` file, or a folder holding SystemStructure.ssd."""
    path = Path(path)
    return path.suffix.lower() in (".ssp", ".ssd") or (path / SSD_NAME).is_file()


def read_ssp(path: str | os.PathLike, overrides: dict[str, Any] | None = None):
    """The Scenario an SSP archive or folder describes (ours, or another tool's within what a
    scenario can express), validated exactly like a scenario file; `overrides` as for
    load_scenario. Problems name the SSD and its line."""
    from .scenario import parse_scenario  # late: scenario.py dispatches SSP paths to this module

    path = Path(path)
    ssd_path, label = _locate_ssd(path)
    reader = _SsdReader(ssd_path, label)
    text = tomli_w.dumps(reader.document())  # the equivalent scenario file, kept as Scenario.text
    try:
        return parse_scenario(text, path, overrides)
    except ScenarioError as exc:
        raise ScenarioError([reader.relabel(problem, str(path)) for problem in exc.problems]) from None


def _locate_ssd(path: Path) -> tuple[Path, str]:
    """(the SystemStructure.ssd to parse, how messages name it)."""
    if path.is_dir():
        ssd = path / SSD_NAME
        if not ssd.is_file():
            raise ScenarioError(f"{path}: folder holds no {SSD_NAME}")
        return ssd, str(ssd)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such file or folder")
    if path.suffix.lower() == ".ssd":
        return path, str(path)
    if not zipfile.is_zipfile(path):
        raise ScenarioError(f"{path}: not an SSP archive (not a zip file)")
    return _extracted(path) / SSD_NAME, f"{path}/{SSD_NAME}"


def _extracted(archive: Path) -> Path:
    """The archive unpacked into a cache folder named by its content hash: FMU paths stay valid
    for the whole process and its workers, and unpacking the same archive again costs nothing."""
    digest = hashlib.sha256(archive.read_bytes()).hexdigest()[:20]
    target = Path(tempfile.gettempdir()) / "orchestrator-ssp" / digest
    if (target / SSD_NAME).is_file():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{digest}."))
    try:
        with zipfile.ZipFile(archive) as zf:
            if SSD_NAME not in zf.namelist():
                raise ScenarioError(f"{archive}: archive holds no {SSD_NAME}")
            zf.extractall(staging)  # extractall keeps every member inside `staging`
        try:
            os.rename(staging, target)
        except OSError:  # another process unpacked the same archive first: use its copy
            if not (target / SSD_NAME).is_file():
                raise
    except zipfile.BadZipFile as exc:
        raise ScenarioError(f"{archive}: broken SSP archive ({exc})") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return target


_PROBLEM = re.compile(r"^(?P<where>.*?)(?::\d+)?: (?P<key>[\w.\-]+(?: [\w.\-=]+)?): (?P<message>.*)$")


class _SsdReader:
    """Turns one SystemStructure.ssd into a scenario document (the dict a scenario TOML file
    parses into), collecting every problem with its SSD line before failing once. It remembers
    where each scenario key came from, so the scenario validator's problems can name SSD lines."""

    def __init__(self, ssd_path: Path, label: str):
        self.ssd_path, self.label = ssd_path, label
        self.base = ssd_path.parent
        self.problems: list[str] = []
        self.lines: dict[str, int] = {}  # scenario key (or connection text) -> SSD line

    def problem(self, node, text: str) -> None:
        line = f":{node.sourceline}" if node is not None and node.sourceline else ""
        self.problems.append(f"{self.label}{line}: {text}")

    def relabel(self, problem: str, scenario_path: str) -> str:
        """A scenario-validator problem about the equivalent TOML, re-pointed at the SSD line."""
        match = _PROBLEM.match(problem)
        if not match or match["where"] != scenario_path:
            return problem
        key, message = match["key"], match["message"]
        line = next((n for text, n in self.lines.items() if key == "connections" and f'"{text}"' in message), None)
        probe = key
        while line is None and probe:
            line = self.lines.get(probe)
            probe = probe.rpartition(".")[0]
        return f"{self.label}{f':{line}' if line else ''}: {key}: {message}"

    def document(self) -> dict[str, Any]:
        try:
            root = etree.parse(str(self.ssd_path)).getroot()
        except (OSError, etree.XMLSyntaxError) as exc:
            raise ScenarioError(f"{self.label}: not readable XML ({exc})") from None
        self.validate(root, "SystemStructureDescription.xsd")
        if self.problems:
            raise ScenarioError(self.problems)
        system = root.find("ssd:System", NS)
        document: dict[str, Any] = {}
        if root.get("description"):
            document["description"] = root.get("description")
            self.lines["description"] = root.sourceline
        document["connections"] = self.connections(system)
        document["components"] = self.components(system)
        self.system_bindings(system, document["components"])
        document.update(self.experiment(root.find("ssd:DefaultExperiment", NS), root))
        if self.problems:
            raise ScenarioError(self.problems)
        return document

    def validate(self, root, schema_file: str) -> None:
        schema = etree.XMLSchema(file=str(_SCHEMA_DIR / schema_file))
        if not schema.validate(root):
            for entry in schema.error_log:
                where = self.label if Path(entry.filename or self.ssd_path) == self.ssd_path else entry.filename
                self.problems.append(f"{where}:{entry.line}: not valid SSP 1.0: {entry.message}")

    # -- elements
    def components(self, system) -> dict[str, dict[str, Any]]:
        components: dict[str, dict[str, Any]] = {}
        for node in system.findall("ssd:Elements/*", NS):
            kind = etree.QName(node).localname
            name = node.get("name")
            if kind != "Component":
                self.problem(node, f"{kind} {name!r}: only FMU components are supported "
                                   "(no nested systems or signal dictionaries)")
                continue
            if node.get("type", FMU_TYPE) != FMU_TYPE:
                self.problem(node, f"component {name}: type {node.get('type')!r} is not an FMU ({FMU_TYPE})")
                continue
            key = f"components.{name}"
            self.lines[key] = node.sourceline
            parameters: dict[str, Any] = {}
            for binding in node.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                for parameter, value, line in self.binding_values(binding):
                    variable = binding.get("prefix", "") + parameter
                    parameters[variable] = value  # later bindings take priority (SSP 1.0)
                    self.lines[f"{key}.parameters.{variable}"] = line
            components[name] = {"fmu": str(self.resolve(node.get("source"), node))}
            if parameters:
                components[name]["parameters"] = parameters
        return components

    def resolve(self, uri: str, node) -> Path:
        parsed = urlparse(uri)
        if parsed.scheme not in ("", "file"):
            self.problem(node, f"source {uri!r}: only files inside the SSP or on disk are supported")
        path = Path(unquote(parsed.path))
        return path if path.is_absolute() else (self.base / path).resolve()

    def binding_values(self, binding) -> list[tuple[str, Any, int]]:
        """(name, value, SSD line) of each parameter of one ParameterBinding, inline or from an .ssv file."""
        if binding.find("ssd:ParameterMapping", NS) is not None:
            self.problem(binding, "ParameterMapping is not supported: name the FMU variables directly")
            return []
        if binding.get("sourceBase", "SSD") != "SSD":
            self.problem(binding, "ParameterBinding sourceBase='component' is not supported")
            return []
        if binding.get("source"):
            ssv_path = self.resolve(binding.get("source"), binding)
            try:
                parameter_set = etree.parse(str(ssv_path)).getroot()
            except (OSError, etree.XMLSyntaxError) as exc:
                self.problem(binding, f"cannot read parameter file {ssv_path} ({exc})")
                return []
            self.validate(parameter_set, "SystemStructureParameterValues.xsd")
            line = binding.sourceline  # lines of another file would mislead
        else:
            parameter_set = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if parameter_set is None:
                return []
            line = None
        found = []
        for node in parameter_set.findall("ssv:Parameters/ssv:Parameter", NS):
            value = self.parameter_value(node)
            if value is not None:
                found.append((node.get("name"), value[0], line or node.sourceline))
        return found

    def parameter_value(self, node) -> tuple[Any] | None:
        """The typed value of one ssv:Parameter, as a 1-tuple (a value may itself be falsy)."""
        typed = node[0] if len(node) else None
        kind = etree.QName(typed).localname if typed is not None else None
        text = typed.get("value", "") if typed is not None else ""
        try:
            if kind == "Real":
                return (float(text),)
            if kind == "Integer":
                return (int(text),)
            if kind == "Boolean":
                return ({"true": True, "1": True, "false": False, "0": False}[text.strip()],)
            if kind == "String":
                return (text,)
        except (KeyError, ValueError):
            self.problem(node, f"parameter {node.get('name')}: bad {kind} value {text!r}")
            return None
        self.problem(node, f"parameter {node.get('name')}: type {kind} is not supported")
        return None

    def system_bindings(self, system, components: dict[str, dict[str, Any]]) -> None:
        """System-level bindings name parameters hierarchically, `component.variable`."""
        for binding in system.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
            for parameter, value, line in self.binding_values(binding):
                dotted = binding.get("prefix", "") + parameter
                element, _, variable = dotted.partition(".")
                if element not in components or not variable:
                    self.problems.append(f"{self.label}:{line}: system parameter {dotted!r} names no "
                                         "component.variable of this system")
                    continue
                components[element].setdefault("parameters", {})[variable] = value
                self.lines[f"components.{element}.parameters.{variable}"] = line

    def connections(self, system) -> list[str]:
        found = []
        for node in system.findall("ssd:Connections/ssd:Connection", NS):
            start, end = node.get("startElement"), node.get("endElement")
            text = f"{start}.{node.get('startConnector')} -> {end}.{node.get('endConnector')}"
            if not start or not end:
                self.problem(node, "connections to the system's own connectors are not supported")
            elif any(etree.QName(child).localname.endswith("Transformation") for child in node):
                self.problem(node, f"connection {text}: transformations are not supported")
            else:
                found.append(text)
                self.lines[text] = node.sourceline
        self.lines["connections"] = system.sourceline
        return found

    # -- experiment
    def experiment(self, node, root) -> dict[str, Any]:
        if node is None or node.get("stopTime") is None:
            self.problem(node if node is not None else root,
                         "DefaultExperiment stopTime is missing: a scenario needs a stop time")
            return {}
        for key in ("experiment", "experiment.start", "experiment.stop", "experiment.step",
                    "experiment.algorithm", "record"):
            self.lines[key] = node.sourceline
        experiment: dict[str, Any] = {"start": float(node.get("startTime", 0.0)), "stop": float(node.get("stopTime"))}
        document: dict[str, Any] = {"experiment": experiment}
        for annotation in node.findall("ssd:Annotations/ssc:Annotation", NS):
            if annotation.get("type") == COSIM_ANNOTATION:
                document.update(self.cosim_annotation(annotation, experiment))
            elif annotation.get("type") == OSP_ANNOTATION and "step" not in experiment:
                fixed = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
                if fixed is not None:
                    experiment["step"] = self.number(fixed, "baseStepSize")
        if "step" not in experiment:
            self.problem(node, f"no communication step: annotate DefaultExperiment with {COSIM_ANNOTATION} or "
                               f"{OSP_ANNOTATION} osp:FixedStepAlgorithm baseStepSize")
        return document

    def cosim_annotation(self, annotation, experiment: dict[str, Any]) -> dict[str, Any]:
        cosim = annotation.find("ar:CoSimulation", NS)
        if cosim is None:
            self.problem(annotation, f"annotation {COSIM_ANNOTATION} holds no ar:CoSimulation element")
            return {}
        experiment["step"] = self.number(cosim, "step")
        if cosim.get("algorithm"):
            experiment["algorithm"] = cosim.get("algorithm")
        node = cosim.find("ar:Record", NS)
        if node is None:
            return {}
        record: dict[str, Any] = {}
        if node.get("all") != "true":
            record["variables"] = [v.get("name") for v in node.findall("ar:Variable", NS)]
        if node.get("interval") is not None:
            record["interval"] = self.number(node, "interval")
        self.lines["record"] = node.sourceline
        return {"record": record}

    def number(self, node, attribute: str) -> float:
        try:
            return float(node.get(attribute))
        except (TypeError, ValueError):
            self.problem(node, f"{attribute} = {node.get(attribute)!r} is not a number (seconds)")
            return float("nan")
