"""Measured receptances: FRF data (files, synthetic), pLSCF identification, modal models.

:mod:`~receptance.models.frf.identify` is the entry point (``identify``, ``read_frf``);
the data types live in :mod:`~receptance.models.frf.data`, the pole estimator in
:mod:`~receptance.models.frf.lscf`, the fitted modal model in
:mod:`~receptance.models.frf.modal`.
"""
