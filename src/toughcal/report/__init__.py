"""Figures, the HTML report and VTU output."""
