"""Floor 4, studies: case files, the design of a case, the Chapter-4 studies, sweeps.

Imports from the simulation, control and models floors only; drawing and reports are the
interface's (:mod:`receptance.plots`, :mod:`receptance.report`, :mod:`receptance.pipeline`).
"""
