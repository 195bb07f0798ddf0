"""Build hook for the optional C code (the package falls back to numpy and Python without it).

- ``neuroavoid._kernels``: the networks' Euler steps (needs only a C compiler);
- ``neuroavoid._loop``: the fused run loop (see neuroavoid/_loop.c); it also needs the MuJoCo
  headers, taken from the mujoco package of the build environment.  At run time
  ``neuroavoid.fastloop`` uses it only with the MuJoCo version it was built against.
"""

from pathlib import Path

from setuptools import Extension, setup


def _mujoco_include() -> list[str]:
    try:
        import mujoco
    except ImportError:
        return []
    include = Path(mujoco.__file__).parent / "include"
    return [str(include)] if (include / "mujoco" / "mujoco.h").exists() else []


extensions = [
    Extension(
        "neuroavoid._kernels",
        ["neuroavoid/_kernels.c"],
        depends=["neuroavoid/_nets.h"],
        extra_compile_args=["-O3"],
        libraries=["m"],
        optional=True,
    )
]
if _mujoco_include():
    extensions.append(
        Extension(
            "neuroavoid._loop",
            ["neuroavoid/_loop.c"],
            depends=["neuroavoid/_nets.h"],
            include_dirs=_mujoco_include(),
            extra_compile_args=["-O3"],
            libraries=["m"],
            optional=True,
        )
    )

setup(ext_modules=extensions)
