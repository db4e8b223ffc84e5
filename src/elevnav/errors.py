"""The errors elevnav raises on purpose, importable without PyTorch."""

from __future__ import annotations

__all__ = ["NonFiniteError"]


class NonFiniteError(RuntimeError):
    """A loss, gradient, weight or value is NaN or infinite; the message names where."""
