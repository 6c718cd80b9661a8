"""Maintenance tools run as ``python -m ambicap.tools.<name>``: not used by the tracking path.

* :mod:`ambicap.tools.train_skin`: rebuilds the shipped skin-colour model from synthetic renders.
"""
