"""Which FMI interface a component runs: its `kind` as written, else Co-Simulation where the FMU
has it and Model Exchange where it has only that (the master integrates it)."""

from __future__ import annotations

from typing import Any

from ..model.fmu import ModelInfo

KINDS = {"co-simulation": "CoSimulation", "model-exchange": "ModelExchange"}


def run_as(model: ModelInfo, kind: Any) -> tuple[ModelInfo | None, str | None]:
    """(the model as the component runs it, None), or (None, why it cannot run as asked)."""
    if kind is not None and kind not in KINDS:
        return None, f"kind {kind!r} is none of {', '.join(map(repr, KINDS))}"
    if kind is None:
        kind = "co-simulation" if model.co_simulation else "model-exchange" if model.me is not None else None
    if kind is None:
        if "ScheduledExecution" in model.interfaces:
            return None, "clocks (Scheduled Execution) are not supported"
        return None, "neither Co-Simulation nor Model Exchange (no <CoSimulation> or <ModelExchange> element)"
    if kind == "co-simulation":
        if not model.co_simulation:
            return None, 'no <CoSimulation> element (kind = "model-exchange" runs its Model Exchange interface)'
        return model, None
    if model.me is None:
        return None, "no <ModelExchange> element: it runs as Co-Simulation only"
    return model.as_model_exchange(), None
