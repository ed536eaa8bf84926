"""The project's own plant FMU: its variable table and its build.

* :mod:`cosim.plant_fmu.description`: the one variable table (``fmu/variables.toml``)
  and the files made from it (modelDescription.xml for FMI 2 and 3, the C header);
* :mod:`cosim.plant_fmu.build`: CMake build of the C sources into ``.fmu`` files.

May import the base modules only (:mod:`cosim.errors`, :mod:`cosim.package_data`,
:mod:`cosim.version`).
"""
