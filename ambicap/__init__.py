"""ambicap: markerless human motion capture from ambient cameras."""

__version__ = "0.1.0"
