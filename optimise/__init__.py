"""Gradient-based parameter selection for diffveh (optax)."""
