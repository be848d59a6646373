"""Robustness sweeps: grids and Monte-Carlo samples of a case, their evaluation and theory.

:mod:`~receptance.studies.sweep.spec` parses what to sweep,
:mod:`~receptance.studies.sweep.run` plans and runs the batches (local processes or Dask),
:mod:`~receptance.studies.sweep.evaluate` simulates or evaluates one batch,
:mod:`~receptance.studies.sweep.theory` is the linear-loop theory a sweep is checked against.
"""
