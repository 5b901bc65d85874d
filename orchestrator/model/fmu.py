"""What the orchestrator knows of an FMU file without instantiating it (read by `orchestrator.fmi`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Variable:
    name: str
    value_reference: int
    type: str  # "Real", "Integer", "Boolean", "String" or "Enumeration"
    causality: str  # "parameter", "input", "output", "local", ...
    variability: str
    description: str
    start: str | None  # as written in modelDescription.xml
    unit: str = ""  # its own or its declared type's; "" when none


@dataclass(frozen=True)
class ModelInfo:
    """The parts of an FMU's modelDescription.xml that validation and the master use."""

    path: Path
    guid: str
    model_identifier: str
    co_simulation: bool
    variables: dict[str, Variable]
    feedthrough: dict[str, frozenset[str]]  # output -> inputs it depends on directly

    def with_causality(self, *causalities: str) -> list[str]:
        return [v.name for v in self.variables.values() if v.causality in causalities]
