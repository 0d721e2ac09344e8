"""Layer 3, simulations: the closed-loop lap, its metrics and costs, parameter grids and batches,
the steady-state test and the open-loop manoeuvres. Physics only, no files or figures.
"""
