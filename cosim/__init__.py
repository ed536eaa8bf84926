"""Co-simulation master: steps a plant FMU with fmpy and closes the loop with a controller."""

from cosim.version import __version__ as __version__
