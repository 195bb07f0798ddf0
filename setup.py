"""Build hook for the optional C kernels (the package falls back to numpy without them)."""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "neuroavoid._kernels",
            ["neuroavoid/_kernels.c"],
            extra_compile_args=["-O3"],
            optional=True,
        )
    ]
)
