"""The paper's simulation study (§VI) at the original scale: grids, the runner, outputs and Figure 5.

- :mod:`~teleassist.sim.grid`: :class:`Grid`, the presets ``paper`` and ``argallab-2020``, :class:`Design`;
- :mod:`~teleassist.sim.runner`: chunks, seeds, :class:`ChunkRunner`, :func:`run_grid`;
- :mod:`~teleassist.sim.outputs`: the episode table, summaries and paired comparisons;
- :mod:`~teleassist.sim.study`: :func:`simulate`, a whole run into a folder;
- :mod:`~teleassist.sim.figure`: the paper's Figure 5;
- :mod:`~teleassist.sim.findings`: the paper's finding, checked on a run.
"""
