"""The FMI layer: the only place that touches fmpy, ctypes and FMI status codes.

`read_model_info` inspects an FMU without instantiating it; `new_instance` gives an instance of the
FMU's FMI version (`FmuInstance`: 2.0, `Fmi3Instance`: 3.0, both an `Instance`) that runs one
co-simulation and hands the master prebound calls on value buffers (`TypedBuffer`, one per kind of FMI
call); `Status` names the FMI status codes those calls return; `free_slave` frees any fmpy slave without pythonfmu's
use-after-free at process exit.
"""

from ..model.fmu import ModelInfo
from .buffers import TypedBuffer
from .instance import FmuInstance
from .model_description import ModelFileError, read_model_info
from .protocol import Instance
from .status import Status
from .teardown import free_slave


def new_instance(name: str, model: ModelInfo) -> Instance:
    """An instance of the FMU's own FMI version and of the interface it runs (not yet opened), in a
    worker process of its own where the model says `isolation = "process"`."""
    if model.isolation == "process":
        from .isolated import IsolatedInstance

        return IsolatedInstance(name, model)
    if model.model_exchange_run:
        from .me_instance import new_model_exchange_instance

        return new_model_exchange_instance(name, model)
    if model.fmi3:
        from .fmi3_instance import Fmi3Instance

        return Fmi3Instance(name, model)
    return FmuInstance(name, model)


__all__ = ["FmuInstance", "Instance", "ModelFileError", "Status", "TypedBuffer", "free_slave", "new_instance",
           "read_model_info"]
