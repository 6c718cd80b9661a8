"""The error of the multi-camera input: :class:`InputError`, with the input field it is about.

The library names what is wrong in its own terms; a front end (the command
line) maps :attr:`InputError.field` to its own option names.
"""

from __future__ import annotations

__all__ = ["InputError", "INPUT_FIELDS"]

#: Values of :attr:`InputError.field`: the parameters of :func:`ambicap.io.open_inputs`
#: (and ``holdout``, the camera a tracking run leaves out, and ``oracle``, the folder of oracle cues).
INPUT_FIELDS = ("scene", "calib", "videos", "cameras", "frames", "background", "fps", "holdout", "oracle")


class InputError(ValueError):
    """An input (calibration, video, image folder, camera selection) is missing or inconsistent.

    Parameters
    ----------
    message : one line naming the file, camera or value.
    field : which input the problem is about (one of :data:`INPUT_FIELDS`), or
        None when the message alone says it (e.g. a file that cannot be read).
    """

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field

    def __reduce__(self):
        return type(self), (str(self), self.field)
