"""Floor 3, simulation: the true plant and the closed loop, stepped exactly; results.

Imports from the control and models floors only.
"""
