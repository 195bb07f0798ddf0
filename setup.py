"""Build hook for the compiled core ``neuroavoid.control._core`` (``neuroavoid/control/_core.c``).

``_core.c`` is a unity build: it includes the core's parts (``neuroavoid/control/_*.c``, one per
concept, with their ``_*.h`` headers) so that they compile as one translation unit, as when they
were one file (the same inlining across parts, so the same machine code and the same results;
the parts' functions stay static).  The parts are the extension's ``depends``: editing one
rebuilds it.

The core is a required part of the package: it is the controller.  It needs only a C compiler
(no MuJoCo headers: it reads views of MjData fields that Python binds), so one build works with
every MuJoCo release that ``pyproject.toml`` accepts.  It is loaded with ctypes, not imported.
"""

import shutil
import sysconfig
from pathlib import Path

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext


class BuildCore(build_ext):
    def run(self) -> None:
        compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
        if shutil.which(compiler) is None and shutil.which("cc") is None:
            raise SystemExit(
                "neuroavoid needs a C compiler to build its compiled core "
                "(neuroavoid/control/_core.c); "
                f"none found (looked for {compiler!r} and 'cc'). Install one, e.g. "
                "'apt-get install gcc' on Debian/Ubuntu, and reinstall."
            )
        super().run()

    def get_export_symbols(self, ext):  # a ctypes library: no PyInit_ function
        return []


setup(
    ext_modules=[
        Extension(
            "neuroavoid.control._core",
            ["neuroavoid/control/_core.c"],
            depends=sorted(
                p.as_posix()
                for p in Path("neuroavoid/control").glob("_*.[ch]")
                if p.name != "_core.c"
            ),
            extra_compile_args=[
                "-O3",
                "-fexceptions",
                "-fvisibility=hidden",
                "-fopenmp-simd",  # the hot loops' `omp simd` reductions (no OpenMP runtime)
                "-fno-math-errno",  # sqrt without an errno path, so such loops vectorize
            ],
            libraries=["m"],
        )
    ],
    cmdclass={"build_ext": BuildCore},
)
