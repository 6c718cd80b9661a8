"""Drawing: skeletons over camera images, contact sheets of frames."""

from .draw import contact_sheet, draw_skeleton

__all__ = ["contact_sheet", "draw_skeleton"]
