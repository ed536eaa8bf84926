"""The loop: the master that steps a plant at a fixed communication step and closes it
with a controller, and everything that runs inside it.

* :mod:`cosim.loop.master`: :class:`~cosim.loop.master.Master`, its checks, the choice
  of loop and the Python loop (the reference);
* :mod:`cosim.loop.compiled`, :mod:`cosim.loop.kernel`: the compiled loop and its kernel;
* :mod:`cosim.loop.columns`: the column schema every other part reads;
* :mod:`cosim.loop.events`: the observer protocol (:class:`~cosim.loop.events.RunInfo`,
  :class:`~cosim.loop.events.RunOutcome`);
* :mod:`cosim.loop.observers`: the recorder and the progress bar;
* :mod:`cosim.loop.blocks`: reference model, disturbance, actuator fault;
* :mod:`cosim.loop.hardware`: actuator and sensor effects between the parts;
* :mod:`cosim.loop.pacing`: real-time pacing; :mod:`cosim.loop.sizing`: the memory check;
* :mod:`cosim.loop.checks`: the check of the applied signals.

May import: :mod:`cosim.fmi` (the compiled Model Exchange step), :mod:`controller`, and
the base modules (:mod:`cosim.errors`, :mod:`cosim.plant`, :mod:`cosim.metrics`). It
writes no files and knows no scenario.
"""
