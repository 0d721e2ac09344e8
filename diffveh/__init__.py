"""diffveh: a differentiable 10-DOF vehicle-handling lap simulator in JAX."""

__version__ = "0.1.0"
