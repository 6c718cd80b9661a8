"""Calibration boards: their description, their corners in the board frame, and their detection in images.

Boards
------
Two kinds, both detected by OpenCV's own code (main module since OpenCV 4.7,
so the headless wheel has them):

* **ChArUco** (``charuco:SXxSY:SQUARE:MARKER:DICT``, e.g.
  ``charuco:7x5:0.04:0.03:DICT_4X4_50``): ``SX x SY`` chessboard squares of
  side ``SQUARE`` metres with ArUco markers of side ``MARKER`` metres from the
  dictionary ``DICT`` in the white squares (``cv2.aruco.CharucoBoard``, the
  layout of ``CharucoBoard.generateImage``, which is what one prints).
  Detected by ``cv2.aruco.CharucoDetector.detectBoard``: every inner corner
  has an identity, so a partly seen board still gives corners that are the
  same physical points in every camera. This is the board to use for
  extrinsics.
* **Checkerboard** (``checkerboard:SXxSY:SQUARE``): ``SX x SY`` squares, so
  ``(SX-1) x (SY-1)`` inner corners, detected by ``cv2.findChessboardCornersSB``
  (Duda & Frese, "Accurate detection and localization of checkerboard
  corners for calibration", BMVC 2018), or where that fails by the classic
  ``cv2.findChessboardCorners`` refined by ``cv2.cornerSubPix``. The whole board must be visible, and
  the corner order is only defined up to the board's symmetry (a half turn):
  good for intrinsics, and for extrinsics only where the cameras see the
  board from the same side with little roll between them.

Board frame
-----------
OpenCV's ChArUco convention, used for both kinds: origin at the outer corner
of the first square (the top-left corner of the generated image), ``x``
along the ``SX`` squares (image right), ``y`` along the ``SY`` squares (image
down), ``z = x cross y`` into the board (away from whoever looks at the
printed side). Inner corner ``(i, j)``, ``i < SX-1``, ``j < SY-1``, is at
``((i+1) SQUARE, (j+1) SQUARE, 0)`` metres and has id ``j (SX-1) + i``.

Detected corners are pixels in the image's own convention (origin at the
centre of the top-left pixel, as :class:`~ambicap.cameras.camera.Camera`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .validate import CalibrationError

__all__ = ["BoardSpec", "parse_board", "detect_board", "read_frames", "board_texture"]

_IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True)
class BoardSpec:
    """A planar calibration board.

    Attributes
    ----------
    kind : "charuco" or "checkerboard".
    squares : (SX, SY) number of chessboard squares along board x and y.
    square : square side, metres.
    marker : ArUco marker side, metres (ChArUco only, else 0).
    dictionary : name of the ArUco dictionary, e.g. ``"DICT_4X4_50"`` (ChArUco only).
    """

    kind: str
    squares: tuple[int, int]
    square: float
    marker: float = 0.0
    dictionary: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("charuco", "checkerboard"):
            raise CalibrationError(f"board: unknown kind {self.kind!r} (use charuco or checkerboard)")
        sx, sy = self.squares
        if sx < 3 or sy < 3:
            raise CalibrationError(f"board: needs at least 3x3 squares, got {sx}x{sy}")
        if self.kind == "checkerboard" and min(sx, sy) < 4:
            # OpenCV's checkerboard detector needs at least 3x3 inner corners
            raise CalibrationError(
                f"board: a checkerboard needs at least 4x4 squares (3x3 inner corners), got {sx}x{sy}"
            )
        if not self.square > 0:
            raise CalibrationError(f"board: the square side must be positive metres, got {self.square}")
        if self.kind == "charuco":
            if not 0 < self.marker < self.square:
                raise CalibrationError(
                    f"board: the marker side ({self.marker} m) must be positive and smaller than the square "
                    f"({self.square} m)"
                )
            if not hasattr(cv2.aruco, self.dictionary) or not self.dictionary.startswith("DICT_"):
                raise CalibrationError(f"board: unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_4X4_50)")

    @property
    def inner(self) -> tuple[int, int]:
        """Inner corners along x and y: ``(SX-1, SY-1)``."""
        return self.squares[0] - 1, self.squares[1] - 1

    @property
    def n_corners(self) -> int:
        """Number of inner corners (the board's points)."""
        return self.inner[0] * self.inner[1]

    @property
    def extent(self) -> tuple[float, float]:
        """Board size ``(SX SQUARE, SY SQUARE)`` in metres."""
        return self.squares[0] * self.square, self.squares[1] * self.square

    def object_points(self) -> np.ndarray:
        """Inner corners in the board frame, shape (n_corners, 3), metres, indexed by corner id."""
        nx, ny = self.inner
        i, j = np.meshgrid(np.arange(nx), np.arange(ny))
        pts = np.zeros((nx * ny, 3))
        pts[:, 0] = (i.ravel() + 1) * self.square
        pts[:, 1] = (j.ravel() + 1) * self.square
        return pts

    def cv_board(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV ChArUco board (ChArUco only)."""
        d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard(self.squares, self.square, self.marker, d)

    def __str__(self) -> str:
        sx, sy = self.squares
        if self.kind == "charuco":
            return f"charuco:{sx}x{sy}:{self.square:g}:{self.marker:g}:{self.dictionary}"
        return f"checkerboard:{sx}x{sy}:{self.square:g}"


def parse_board(text: str) -> BoardSpec:
    """Parse ``charuco:7x5:0.04:0.03:DICT_4X4_50`` or ``checkerboard:10x7:0.03`` (squares, metres)."""
    parts = str(text).strip().split(":")
    kind = parts[0].lower()
    want = {"charuco": 5, "checkerboard": 3}
    if kind not in want or len(parts) != want[kind]:
        raise CalibrationError(
            f"board {text!r}: expected charuco:SXxSY:SQUARE_M:MARKER_M:DICT (e.g. charuco:7x5:0.04:0.03:DICT_4X4_50) "
            "or checkerboard:SXxSY:SQUARE_M (squares, not inner corners)"
        )
    try:
        sx, sy = (int(v) for v in parts[1].lower().split("x"))
        square = float(parts[2])
        marker = float(parts[3]) if kind == "charuco" else 0.0
    except ValueError:
        raise CalibrationError(f"board {text!r}: squares must look like 7x5 and lengths be numbers in metres") from None
    dictionary = parts[4].upper() if kind == "charuco" else ""
    return BoardSpec(kind, (sx, sy), square, marker, dictionary)


class _Detector:
    """Reusable detector of one board (OpenCV's detectors hold state worth building once)."""

    def __init__(self, board: BoardSpec):
        self.board = board
        if board.kind == "charuco":
            self._charuco = cv2.aruco.CharucoDetector(board.cv_board())

    def __call__(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        if self.board.kind == "charuco":
            corners, ids, _, _ = self._charuco.detectBoard(gray)
            if ids is None or len(ids) == 0:
                return np.zeros(0, int), np.zeros((0, 2))
            return np.asarray(ids, int).ravel(), np.asarray(corners, np.float64).reshape(-1, 2)
        return self._checkerboard(gray)

    def _checkerboard(self, gray: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The sector-based detector first; the classic one (on a reduced copy, refined at full size) where it fails.

        On real phone views of a small board the sector-based detector alone misses most views; the classic one
        finds them, and where both find the board their corners agree to about the calibrations' RMS
        (docs/decisions/calibration.md, "Calibration from real board images"). The sector-based one stays first:
        it is the more accurate on sharp images (Duda & Frese) and keeps the rendered boards' results.
        """
        inner = self.board.inner
        found, corners = cv2.findChessboardCornersSB(gray, inner, flags=cv2.CALIB_CB_ACCURACY)
        if found:
            return np.arange(self.board.n_corners), np.asarray(corners, np.float64).reshape(-1, 2)
        # The classic detector's quad search grows with the pixel count: search a copy whose long side is at
        # most 1000 px, then refine the corners in the full image.
        scale = min(1.0, 1000.0 / max(gray.shape))
        small = gray if scale == 1.0 else cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(small, inner, flags=flags)
        if not found:
            return np.zeros(0, int), np.zeros((0, 2))
        # cv2 pixel centres are at integer coordinates, so resizing maps x to (x + 0.5) / scale - 0.5.
        px = (np.asarray(corners, np.float64).reshape(-1, 2) + 0.5) / scale - 0.5
        grid = px.reshape(inner[1], inner[0], 2)
        spacing = min(
            np.linalg.norm(np.diff(grid, axis=0), axis=2).min(), np.linalg.norm(np.diff(grid, axis=1), axis=2).min()
        )
        # A refinement window well inside one square, so that it sees a single saddle point.
        half = int(np.clip(0.3 * spacing, 2, 15))
        criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-3)
        refined = cv2.cornerSubPix(gray, px.astype(np.float32).reshape(-1, 1, 2), (half, half), (-1, -1), criteria)
        return np.arange(self.board.n_corners), np.asarray(refined, np.float64).reshape(-1, 2)


def detect_board(board: BoardSpec, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Board corners found in one image.

    Parameters
    ----------
    board : the board.
    image : (H, W) grey or (H, W, 3) BGR uint8 image.

    Returns
    -------
    ids : (M,) int corner ids (rows of :meth:`BoardSpec.object_points`); empty when not found.
    pixels : (M, 2) float pixel coordinates of those corners.
    """
    return _Detector(board)(image)


def read_frames(path: str | os.PathLike, step: int = 1, colour: bool = False) -> Iterator[tuple[int, np.ndarray]]:
    """Frames of a video file, a folder of images (sorted by name) or a single image, as grey uint8.

    Yields ``(frame index, (H, W) uint8)`` for every ``step``-th frame (``colour``: ``(H, W, 3)`` BGR
    instead). The index counts all frames of the source, so that synchronised videos of several
    cameras give the same index for the same instant.
    """
    flag = cv2.IMREAD_COLOR if colour else cv2.IMREAD_GRAYSCALE
    path = Path(path)
    if not path.exists():
        raise CalibrationError(f"{path}: no such file or folder")
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in _IMAGE_SUFFIXES)
        if not files:
            raise CalibrationError(f"{path}: folder holds no images ({', '.join(_IMAGE_SUFFIXES)})")
        for i, f in enumerate(files):
            if i % step == 0:
                img = cv2.imread(str(f), flag)
                if img is None:
                    raise CalibrationError(f"{f}: cannot read the image")
                yield i, img
        return
    if path.suffix.lower() in _IMAGE_SUFFIXES:
        img = cv2.imread(str(path), flag)
        if img is None:
            raise CalibrationError(f"{path}: cannot read the image")
        yield 0, img
        return
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise CalibrationError(f"{path}: cannot open the video")
    try:
        i = 0
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            if i % step == 0:
                yield i, frame if colour else cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
            i += 1
        if i == 0:
            raise CalibrationError(f"{path}: the video has no readable frame")
    finally:
        cap.release()


def board_texture(board: BoardSpec, px_per_square: int = 40) -> np.ndarray:
    """The printed board as an image, (SY px, SX px) uint8, no margin.

    Texture pixel ``(c, r)`` covers board ``x`` in ``[c, c+1) SQUARE / px`` (so
    its centre is at ``(c + 0.5) SQUARE / px``); the first square is black, as
    OpenCV draws ChArUco boards.
    """
    sx, sy = board.squares
    size = (sx * px_per_square, sy * px_per_square)
    if board.kind == "charuco":
        return board.cv_board().generateImage(size, marginSize=0, borderBits=1)
    r, c = np.mgrid[0 : size[1], 0 : size[0]] // px_per_square
    return np.where((r + c) % 2 == 0, 0, 255).astype(np.uint8)
