"""Floor 1, models: second-order systems, small LTI blocks, measured FRFs and modal models.

Nothing here imports from the floors above (control, simulation, studies, interface).
"""
