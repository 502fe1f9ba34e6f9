"""Figures (matplotlib) and meshcat scenes, viewers and HTML export."""
