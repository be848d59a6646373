"""Matplotlib figures (floor 5). One module per family of figures; all render headless (Agg).

Import the submodule you need, e.g. ``from receptance.plots import deadzone``.
"""

import matplotlib

matplotlib.use("Agg")
