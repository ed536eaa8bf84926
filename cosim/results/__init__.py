"""A run's result files: what they hold and how they are written.

* :mod:`cosim.results.writes`: atomic writes (JSON, text, the timeseries CSV);
* :mod:`cosim.results.columns`: the columns' units and descriptions;
* :mod:`cosim.results.csv_format`: every float as its shortest round-trip text;
* :mod:`cosim.results.streaming`: rows streamed to ``timeseries.csv`` while a run goes;
* :mod:`cosim.results.whole_writes`: writes that an exit on purpose waits for;
* :mod:`cosim.results.folder`: the truthful result folder (staging, publishing, ``previous/``).

May import: :mod:`cosim.loop` (the column schema and the observer protocol) and the base
modules. It never runs anything.
"""
