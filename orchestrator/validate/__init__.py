"""The one validator: every front end's spec is checked here against the FMUs it names."""

from .scenario import validate_scenario
from .sweep import validate_sweep

__all__ = ["validate_scenario", "validate_sweep"]
