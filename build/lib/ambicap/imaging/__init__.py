"""Image formats shared by the synthesiser, the cue front end and the I/O: Bayer mosaics.

A leaf package: it imports nothing from ambicap, so every other package may use it.
"""

from .bayer import BAYER_LAYOUTS, BAYER_PATTERNS, bayer_code, demosaic, mosaic, pattern_name

__all__ = ["BAYER_LAYOUTS", "BAYER_PATTERNS", "bayer_code", "demosaic", "mosaic", "pattern_name"]
