"""Kept for imports written before ``Problem`` moved to :mod:`skysense.core.problems`."""

from skysense.core.problems import Problem, Problems

__all__ = ["Problem", "Problems"]
