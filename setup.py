"""Build of the optional compiled kernel ``platvib.analysis._modal`` (everything else is in
pyproject.toml). The kernel is optional: if it does not compile, the install goes on and
``platvib.analysis.modes`` uses its pure-Python path (the same answers, slower)."""

from __future__ import annotations

import os
import sys

from setuptools import Extension, setup


def _eigen_include() -> list[str]:
    """Eigen's headers from the ``cmeel-eigen`` build requirement (``cmeel.prefix``)."""
    for entry in sys.path:
        path = os.path.join(entry, "cmeel.prefix", "include", "eigen3")
        if os.path.isfile(os.path.join(path, "Eigen", "Core")):
            return [path]
    return []


def _extensions() -> list[Extension]:
    try:
        import pybind11
    except ImportError:  # no build requirements (e.g. --no-build-isolation): pure Python
        return []
    return [
        Extension(
            "platvib.analysis._modal",
            ["platvib/analysis/_modal.cpp"],
            include_dirs=[pybind11.get_include(), *_eigen_include()],
            language="c++",
            extra_compile_args=["-std=c++17", "-O3", "-DNDEBUG", "-fvisibility=hidden"],
            optional=True,
        )
    ]


setup(ext_modules=_extensions())
