"""What both model description readers share: the archive's checks, its declared FMI version, the
DefaultExperiment and the UnitDefinitions as fmpy reads them (the same for FMI 2.0 and 3.0)."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path
from xml.etree import ElementTree

from ..model.fmu import ModelExchangeInfo, UnitInfo, Variable
from .unpack import FMU_LIMITS, ArchiveRefused, checked_entries, read_entry

MAX_DESCRIPTION_BYTES = 64 * 2**20  # an unpacked modelDescription.xml larger than this is refused
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class ModelFileError(Exception):
    """The file is not a readable FMI 2.0 or 3.0 FMU; the message says why (for validation)."""


def file_key(path: str | Path) -> tuple[Path, int, int]:
    """(resolved path, size, modification time) of an FMU file: what the readers' caches are keyed
    by; ModelFileError if it is missing or no file."""
    path = Path(path).resolve()
    try:
        stat = path.stat()
    except OSError:
        raise ModelFileError("file not found") from None
    if not path.is_file():
        raise ModelFileError("not a file")
    return path, stat.st_size, stat.st_mtime_ns


def check_archive(path: Path) -> tuple[str, ...]:
    """The archive's files under binaries/ ("platform/file"), once it is known to be an FMU whose
    names extract_fmu unpacks (backslashes read as separators, as some tools write them; nothing
    outside the folder, no links, no name twice) and whose modelDescription.xml inflates to at most
    MAX_DESCRIPTION_BYTES (counted as it inflates, not as the archive declares)."""
    try:
        with zipfile.ZipFile(path) as archive:
            names = [name for _, name in checked_entries(archive, FMU_LIMITS)]
        if "modelDescription.xml" not in names:
            raise KeyError("modelDescription.xml")
        read_entry(path, "modelDescription.xml", MAX_DESCRIPTION_BYTES)
    except ArchiveRefused as exc:
        raise ModelFileError(f"refused: {exc}") from None
    except zipfile.BadZipFile:
        raise ModelFileError("not an FMU (not a zip archive)") from None
    except KeyError:
        raise ModelFileError("not an FMU (no modelDescription.xml in the archive)") from None
    except OSError as exc:
        raise ModelFileError(f"cannot read the file ({exc.strerror or exc})") from None
    return tuple(name.removeprefix("binaries/") for name in names
                 if name.startswith("binaries/") and not name.endswith("/"))


def stated_version(path: str | Path) -> str | None:
    """The fmiVersion of the model description's root element, read without parsing the rest
    (None: unreadable, for fmpy to say why)."""
    try:
        with zipfile.ZipFile(path) as archive, archive.open("modelDescription.xml") as xml:
            _, root = next(ElementTree.iterparse(xml, events=("start",)))
    except (ElementTree.ParseError, StopIteration, OSError, KeyError, zipfile.BadZipFile):
        return None
    return root.get("fmiVersion")


def units_of(md) -> dict[str, UnitInfo]:
    """The UnitDefinitions (a unit without a BaseUnit is left out: its dimension is unknown)."""
    units = {}
    for unit in getattr(md, "unitDefinitions", None) or ():
        base = getattr(unit, "baseUnit", None)
        if base is None or not unit.name:
            continue
        try:
            exponents = tuple(int(getattr(base, name, 0) or 0) for name in BASE_UNITS)
            factor, offset = float(getattr(base, "factor", 1.0) or 1.0), float(getattr(base, "offset", 0.0) or 0.0)
        except (TypeError, ValueError):
            raise ModelFileError(f"unit {unit.name}: a BaseUnit with a value that is not a number") from None
        if not (math.isfinite(factor) and math.isfinite(offset) and factor != 0):
            raise ModelFileError(f"unit {unit.name}: BaseUnit factor {factor} / offset {offset} unusable")
        units[unit.name] = UnitInfo(exponents, factor, offset)
    return units


def default_experiment_of(experiment) -> dict[str, float]:
    """The start, stop, step and tolerance of a DefaultExperiment that are given and finite."""
    found = {}
    for key, attribute in (("start", "startTime"), ("stop", "stopTime"), ("step", "stepSize"),
                           ("tolerance", "tolerance")):
        given = getattr(experiment, attribute, None)
        if given is None:
            continue
        try:
            value = float(given)
        except (TypeError, ValueError):
            continue
        if math.isfinite(value):
            found[key] = value
    return found


def model_exchange_of(md) -> ModelExchangeInfo | None:
    """The <ModelExchange> interface of an fmpy ModelDescription (either version), or None."""
    me = md.modelExchange
    if me is None:
        return None
    states = [unknown.variable.derivative for unknown in md.derivatives]
    names = tuple(element for state in states if state is not None
                  for element in _element_names(state.name, tuple(state.shape or ())))
    count = sum(math.prod(tuple(u.variable.shape or ())) for u in md.derivatives)
    indicators = md.numberOfEventIndicators
    if str(md.fmiVersion).startswith("3"):
        indicators = sum(math.prod(tuple(u.variable.shape or ())) for u in md.eventIndicators)
    can_get_set = bool(me.canGetAndSetFMUstate)
    return ModelExchangeInfo(me.modelIdentifier or "", count, int(indicators or 0),
                             needs_completed_integrator_step=bool(me.needsCompletedIntegratorStep),
                             can_get_set_state=can_get_set,
                             can_serialize_state=can_get_set and bool(me.canSerializeFMUstate),
                             state_names=names)


def _element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    return Variable(name, 0, "Float64", "local", "continuous", "", None, shape=shape).element_names()
