"""Floor 2, control: pole assignment, predictors, the dead zone, adaptive laws, the controller.

Design functions are pure (arrays in, arrays out); runtime objects (predictors, estimators,
the controller) hold state. Imports only from :mod:`receptance.models` and
:mod:`receptance.errors`.
"""
