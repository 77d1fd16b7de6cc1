"""Plots and the self-contained HTML report of a run (matplotlib; never torch)."""

from skysense.report.page import build_report, make_plots

__all__ = ["build_report", "make_plots"]
