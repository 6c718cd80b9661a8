"""The errors of :mod:`ambicap.io`: :class:`InputError` (with the input field it is about), :class:`FileFormatError`.

The library names what is wrong in its own terms; a front end (the command
line) maps :attr:`InputError.field` to its own option names. Both are
``ValueError`` subclasses whose message is one line naming the file, camera or
value (and the field, where there is one).
"""

from __future__ import annotations

__all__ = ["InputError", "FileFormatError", "SceneError", "INPUT_FIELDS"]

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


class FileFormatError(ValueError):
    """A file ambicap reads (scene.json, a CSV table, a TRC file) is missing or malformed.

    The message is one line naming the file and, where there is one, the
    field, row or column. :class:`SceneError` is the scene folder's kind.
    """


class SceneError(FileFormatError):
    """A scene folder or one of its files (scene.json, a CSV table, an image) is missing or malformed."""
