"""Co-simulation master: steps a plant FMU with fmpy and closes the loop with a controller."""

__version__ = "0.1.0"
