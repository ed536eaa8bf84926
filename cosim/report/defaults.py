"""The figures' defaults, apart from :mod:`cosim.report.plot` (numpy, matplotlib): every
``cosim`` command builds the whole parser, whose figure options show them."""

#: Formats a figure can be written in.
FIGURE_FORMATS: tuple[str, ...] = ("png", "pdf", "svg")

#: Default size (inches) of a one-panel-wide figure, and the default raster dpi.
DEFAULT_WIDTH_IN = 8.0
DEFAULT_DPI = 110
