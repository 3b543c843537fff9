"""Figures and tables written by the ``sphkit`` command line (matplotlib, Agg backend)."""
