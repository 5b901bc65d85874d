"""The one validator: every front end's spec is checked here against the FMUs it names."""

from .scenario import validate_scenario
from .sweep import regrid, validate_sweep

__all__ = ["regrid", "validate_scenario", "validate_sweep"]
