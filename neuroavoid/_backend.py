"""Choice between the C kernels (built at install when a compiler is there) and numpy loops.

Set ``NEUROAVOID_KERNELS=numpy`` to force the numpy reference loops.
"""

from __future__ import annotations

import os
from types import ModuleType

_kernels: ModuleType | None
try:
    from neuroavoid import _kernels
except ImportError:  # built without a C compiler: numpy loops only
    _kernels = None

__all__ = ["kernels"]


def kernels() -> ModuleType | None:
    """The C kernel module, or None when absent or disabled by ``NEUROAVOID_KERNELS=numpy``."""
    if os.environ.get("NEUROAVOID_KERNELS", "c") == "numpy":
        return None
    return _kernels
