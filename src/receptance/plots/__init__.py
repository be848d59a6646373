"""Matplotlib figures (floor 5). One module per family of figures; all render headless (Agg).

Import the submodule you need, e.g. ``from receptance.plots import deadzone``. The results'
``.plot()`` methods import these modules when called.

Importing this package selects the Agg backend unless a backend was already chosen: by
``MPLBACKEND`` (Jupyter sets it) or by importing pyplot first. Switching the backend then
would close the user's open figures; the figures of the ``.plot()`` methods are built
without pyplot, so they render with any backend.
"""

import os
import sys

import matplotlib

if "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
    matplotlib.use("Agg")
