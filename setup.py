"""Packaging glue that pyproject.toml cannot express: the data-only packages.

The controller's C core (``controller/csrc``) is package data, compiled on first use
(:mod:`controller.native_build`). The FMU sources (``fmu/``) and the shipped scenarios
(``scenarios/``) stay at the top of the repository, one copy each; ``package_dir``
installs them as the packages
``cosim.fmu_sources`` and ``cosim.scenarios`` (see ``cosim/package_data.py``). The code
packages are found as usual, so a new subpackage of ``cosim`` needs no change here.
Everything else is in ``pyproject.toml``.
"""

from setuptools import find_packages, setup

DATA_PACKAGES = {"cosim.fmu_sources": "fmu", "cosim.scenarios": "scenarios"}

setup(
    packages=find_packages(include=["cosim", "cosim.*", "controller", "controller.*"]) + list(DATA_PACKAGES),
    package_dir=DATA_PACKAGES,
    package_data={
        "": ["*.toml", "*.json"],
        "cosim": ["py.typed"],
        # the C sources, built where the package is installed (controller.native_build)
        "controller": ["csrc/*.c", "csrc/*.h"],
        "cosim.fmi": ["csrc/*.c", "csrc/*.h"],
        "cosim.loop": ["csrc/*.c", "csrc/*.h"],
        "cosim.results": ["csrc/*.c"],
        # the controller FMU's FMI glue and CMake project (cosim.export.controller_c)
        "cosim.export": ["cfmu/CMakeLists.txt", "cfmu/src/*.c", "cfmu/src/*.h"],
        "cosim.fmu_sources": ["CMakeLists.txt", "variables.toml", "CartPendulum.mo", "README.md", "src/*.c", "src/*.h"],
        "cosim.scenarios": ["*.toml"],
    },
    include_package_data=False,
)
