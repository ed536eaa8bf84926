"""The one source of the project's version.

``pyproject.toml`` reads it (``[tool.setuptools.dynamic] version``), ``cosim --version``
prints it, and the FMU's model description carries it as the model ``version``.
"""

__version__ = "0.1.0"
