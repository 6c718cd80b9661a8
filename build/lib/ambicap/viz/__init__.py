"""Drawing: skeletons over camera images, contact sheets, overlay videos and trajectory plots of a run.

This package reads through :mod:`ambicap.io`; :mod:`ambicap.io` never imports it.
"""

from .draw import contact_sheet, draw_skeleton
from .overlay import OverlayWriter, project_skeleton
from .plots import plot_trajectories

__all__ = ["contact_sheet", "draw_skeleton", "OverlayWriter", "project_skeleton", "plot_trajectories"]
