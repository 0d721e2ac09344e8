"""Layer 1, the car: tyre, suspension, powertrain, brakes, resistance, steering, wheels, the 10-DOF
vehicle, its balance levers and starting states, the linear bicycle model and the g-g-v envelope.
Imports only :mod:`diffveh.numerics`.
"""
