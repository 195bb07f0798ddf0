"""The compiled core (``neuroavoid/control/_core.c``): its library, its structures and its
constants.

The core is a required part of the package (built at install; a C compiler is needed).  It is
loaded with ctypes and reads no MuJoCo struct: the controller's context points into views of
``MjData`` fields that :class:`neuroavoid.Controller` binds.  The one MuJoCo function it calls,
in run()'s ground truth, is ``mj_geomDistance``, looked up in the library that MuJoCo's Python
bindings loaded (:func:`mujoco_function`).

:data:`CONSTANTS` (methods, readings, statuses, error codes, limits) is read from the library,
so Python and C share one definition.  ``neuroavoid.control.kernels`` exposes each concept's C
function for the tests, which compare it with its numpy reference.
"""

from __future__ import annotations

import ctypes
import importlib.util
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from neuroavoid.control.modes import C_CODES, Status
from neuroavoid.errors import NeuroavoidError

__all__ = [
    "LIB",
    "CONSTANTS",
    "Ctrl",
    "Run",
    "RUN_POINTER_TYPES",
    "STATUSES",
    "address",
    "put",
    "mujoco_function",
    "exact_work_size",
]


def _load() -> ctypes.CDLL:
    spec = importlib.util.find_spec("neuroavoid.control._core")
    if spec is None or spec.origin is None:
        raise NeuroavoidError(
            "the compiled core neuroavoid.control._core is missing: the package was installed "
            "without "
            "building its C code. Reinstall it where a C compiler is found (pip install .; on "
            "Debian/Ubuntu: apt-get install gcc)"
        )
    return ctypes.CDLL(spec.origin)


LIB = _load()
LIB.na_constants.restype = ctypes.c_char_p
CONSTANTS: dict[str, int] = {
    name: int(value)
    for name, value in (item.split("=") for item in LIB.na_constants().decode().split())
}
LIB.na_contact_distance.restype = ctypes.c_double
CONTACT_DISTANCE = float(LIB.na_contact_distance())


def _check_codes() -> None:
    """The modes' and statuses' codes (neuroavoid.control.modes) are the core's constants."""
    for prefix, codes in C_CODES.items():
        compiled = {
            k[len(prefix) + 1 :]: v for k, v in CONSTANTS.items() if k.startswith(prefix + "_")
        }
        if compiled != {c.name: c.value for c in codes}:
            raise NeuroavoidError(
                f"neuroavoid.control._core's {prefix}_* constants {compiled} do not match "
                f"neuroavoid.control.modes.{codes.__name__}; reinstall the package"
            )


_check_codes()
#: A tick's statuses by code (plain strings; :class:`~neuroavoid.control.modes.Status`).
STATUSES = tuple(s.value for s in Status)

_KINDS = {"p": ctypes.c_void_p, "i": ctypes.c_longlong, "d": ctypes.c_double}


def _structure(name: str, fields_fn: str, size_fn: str) -> type[ctypes.Structure]:
    getattr(LIB, fields_fn).restype = ctypes.c_char_p
    getattr(LIB, size_fn).restype = ctypes.c_longlong
    text = getattr(LIB, fields_fn)().decode()
    fields = [(f, _KINDS[k]) for f, k in (item.split(":") for item in text.split())]
    cls = type(name, (ctypes.Structure,), {"_fields_": fields})
    if ctypes.sizeof(cls) != getattr(LIB, size_fn)():
        raise NeuroavoidError(f"neuroavoid.control._core's {name} layout does not match; reinstall")
    return cls


Ctrl = _structure("Ctrl", "na_ctrl_fields", "na_ctrl_size")
Run = _structure("Run", "na_run_fields", "na_run_size")
LIB.na_run_pointer_types.restype = ctypes.c_char_p
#: The element type in C of each pointer field of :class:`Run` (``"log_t": "double"``, ...).
RUN_POINTER_TYPES: dict[str, str] = dict(
    item.split("=") for item in LIB.na_run_pointer_types().decode().split(";") if item
)

LIB.na_tick.restype = ctypes.c_longlong
LIB.na_tick.argtypes = [ctypes.c_void_p]
LIB.na_bind.restype = None
LIB.na_bind.argtypes = [ctypes.c_void_p]
CONTROL_CALLBACK = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
#: MuJoCo's control callback of run() (``mujoco.set_mjcb_control`` takes it as a C pointer).
na_control = CONTROL_CALLBACK(("na_control", LIB))


def address(array: NDArray[Any]) -> int:
    """The data pointer of a C-contiguous array (refused otherwise)."""
    if not array.flags.c_contiguous:
        raise NeuroavoidError("internal: an array handed to the core is not contiguous")
    return int(array.ctypes.data)


def put(struct, name: str, values, keep: list | dict, dtype=np.float64) -> NDArray[Any]:
    """Point ``struct.name`` at a C-contiguous copy of ``values`` (a 1-element array for an
    empty table, so the pointer is valid), kept alive in ``keep`` (a list, or a dict by name)."""
    a = np.ascontiguousarray(values, dtype=dtype)
    if a.size == 0:
        a = np.zeros(1, dtype=dtype)
    if isinstance(keep, dict):
        keep[name] = a
    else:
        keep.append(a)
    setattr(struct, name, address(a))
    return a


def mujoco_function(name: str) -> int:
    """Address of a MuJoCo C function, looked up through the bindings' own extension module
    (its dependency is the libmujoco the process runs)."""
    lib = ctypes.CDLL(mujoco._functions.__file__)
    try:
        return int(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value or 0)
    except AttributeError as exc:
        raise NeuroavoidError(
            f"MuJoCo {mujoco.__version__} does not export {name}; neuroavoid needs it"
        ) from exc


LIB.na_exact_work_size.restype = ctypes.c_longlong
LIB.na_exact_work_size.argtypes = [ctypes.c_longlong] * 3


def exact_work_size(n: int, m: int, p: int) -> int:
    """Doubles of scratch the core's per-tick exact check needs."""
    return int(LIB.na_exact_work_size(n, m, p))
