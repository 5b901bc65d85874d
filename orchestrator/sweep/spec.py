"""A validated sweep: the base scenario, the grid of variants, their derived values and metrics."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..model.scenario import Scenario
from ..model.spec import SweepSpec


@dataclass(frozen=True)
class Metric:
    """One `[metrics]` entry of a sweep file."""

    name: str
    kind: str
    signal: str
    window: float
    frequency: float | str | None = None  # fixed Hz, or the name of a swept/derived/constant value
    frequency_of: str | None = None  # the signal whose dominant frequency defines the periods
    reference: str | None = None  # phase_lag_deg: the signal the lag is measured against
    tolerance: float | None = None  # periodic: relative cycle-to-cycle spread allowed


@dataclass(frozen=True)
class Variant:
    values: dict[str, float]  # swept and derived values, by column name
    overrides: dict[str, float]  # the ones that set a parameter: instance.variable -> value


@dataclass(frozen=True)
class Sweep:
    path: Path
    scenario: Scenario  # the base scenario with the sweep's [experiment] applied
    grid: dict[str, tuple[float, ...]]  # swept name -> values; the variants are their product
    derived: tuple[str, ...]
    constants: dict[str, float]
    metrics: tuple[Metric, ...]
    variants: tuple[Variant, ...]
    spec: SweepSpec = field(repr=False, compare=False)  # what the file said: validate.regrid starts there
    branch_steps: int | None = None  # [branch]: the variants' values are set after this many steps

    @property
    def parameter_columns(self) -> list[str]:
        return [*self.grid, *self.derived]

    @property
    def columns(self) -> list[str]:
        return [*self.parameter_columns, *(metric.name for metric in self.metrics), "status", "message"]

    def variant_scenario(self, variant: Variant) -> Scenario:
        """The base scenario with the variant's values set (checked when the sweep was validated)."""
        return self.scenario.with_overrides(variant.overrides)
