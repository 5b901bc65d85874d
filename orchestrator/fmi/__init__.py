"""The FMI layer: the only place that touches fmpy, ctypes and FMI status codes.

`read_model_info` inspects an FMU without instantiating it; `FmuInstance` runs one co-simulation
instance and hands the master prebound calls on value buffers (`TypedBuffer`, one per kind of FMI
call); `Status` names the FMI status codes those calls return; `free_slave` frees any fmpy slave without pythonfmu's
use-after-free at process exit.
"""

from .buffers import TypedBuffer
from .instance import FmuInstance
from .model_description import ModelFileError, read_model_info
from .status import Status
from .teardown import free_slave

__all__ = ["FmuInstance", "ModelFileError", "Status", "TypedBuffer", "free_slave", "read_model_info"]
