"""Building pythonfmu blocks into reproducible FMUs, and the FMU libraries that scenarios name."""

from .blocks import Block, find_blocks
from .fmu_build import BuildOutcome, build_block, build_blocks, fmu_guid
from .library import FmuLibrary, FmuReferenceError, libraries, resolve_fmu_reference

__all__ = ["Block", "BuildOutcome", "FmuLibrary", "FmuReferenceError", "build_block", "build_blocks", "find_blocks",
           "fmu_guid", "libraries", "resolve_fmu_reference"]
