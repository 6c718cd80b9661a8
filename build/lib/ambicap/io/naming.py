"""Camera names: matching calibration cameras with video files, image folders and camera indices.

Names are compared after normalisation (:func:`normalise_name`): lower case,
alphanumerics only, ``camera`` shortened to ``cam``, leading zeros of digit
runs dropped, so ``cam01.mp4``, ``cam_01``, ``Cam1`` and ``camera01`` are one
camera. When every source matches a distinct calibration camera the match is
by name (fewer sources than calibration cameras select that subset).
Otherwise, with as many sources as cameras, the unmatched ones are paired in
order (:func:`match_cameras` says so; :func:`ambicap.io.open_inputs` warns).
A selection of cameras (``cameras=``) is resolved against the calibration
first (:func:`select_cameras`); a selection is a list of names or a
comma-separated string (:func:`parse_camera_selection`), and an empty name in
it (``""``, ``","``, ``"cam1,"``) is an error rather than "all cameras": a
front end that splits its option must hand the names over as given. A
mismatch that cannot be resolved is an :class:`~ambicap.io.errors.InputError`
naming both lists, with ``field="cameras"``. One file (or camera index) given
for two cameras is an error too (:func:`check_distinct_sources`,
``field="videos"``): every camera would see the other's view.
"""

from __future__ import annotations

import logging
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from .errors import InputError

__all__ = [
    "IMAGE_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "normalise_name",
    "match_cameras",
    "parse_camera_selection",
    "select_cameras",
    "pick_sources",
    "check_distinct_sources",
]

log = logging.getLogger("ambicap")

IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg")


def normalise_name(name: str) -> str:
    """Key used to match a camera name with a file name.

    ``Path(name).stem`` for names with a known media suffix, lower case,
    alphanumerics only, ``camera`` -> ``cam``, leading zeros of digit runs
    dropped: ``"cam01.mp4"``, ``"cam_01"``, ``"Cam1"``, ``"camera01"`` all give
    ``"cam1"``.
    """
    s = str(name)
    p = Path(s)
    if p.suffix.lower() in IMAGE_EXTENSIONS + VIDEO_EXTENSIONS:
        s = p.stem
    else:
        s = p.name or s
    s = re.sub(r"[^0-9a-z]", "", s.lower())
    s = s.replace("camera", "cam")
    return re.sub(r"\d+", lambda m: str(int(m.group())), s)


def match_cameras(camera_names: Sequence[str], source_names: Sequence[str]) -> tuple[list[tuple[str, int]], str]:
    """Pair calibration cameras with sources by normalised name, else by order.

    Parameters
    ----------
    camera_names : names of the calibration cameras (candidates), in rig order.
    source_names : names (file names, folder names, camera indices) of the sources.

    Returns
    -------
    pairs : [(camera name, source index), ...] in source order.
    how : "name", "partial" (some by name, the rest in order) or "order".

    Raises
    ------
    InputError
        When the sources cannot be matched (more sources than cameras, or fewer
        sources whose names do not all match), naming both lists.
    """
    cams = list(camera_names)
    srcs = list(source_names)
    ckeys = [normalise_name(c) for c in cams]
    skeys = [normalise_name(s) for s in srcs]
    by_key: dict[str, int] = {}
    for i, k in enumerate(ckeys):
        by_key[k] = -1 if k in by_key else i  # -1: ambiguous key
    matched: dict[int, int] = {}  # source index -> camera index
    used: set[int] = set()
    for j, (s, k) in enumerate(zip(srcs, skeys)):
        i = cams.index(s) if s in cams else by_key.get(k, -1)
        if i >= 0 and i not in used and skeys.count(k) == 1:
            matched[j] = i
            used.add(i)
    if len(matched) == len(srcs):
        return [(cams[matched[j]], j) for j in range(len(srcs))], "name"
    if len(srcs) == len(cams):
        rest = iter(i for i in range(len(cams)) if i not in used)
        pairs = [(cams[matched[j]] if j in matched else cams[next(rest)], j) for j in range(len(srcs))]
        return pairs, ("partial" if matched else "order")
    raise InputError(
        f"cannot match {len(srcs)} input(s) {srcs} to the {len(cams)} calibration camera(s) {cams}: "
        "name the cameras to use (in the order of the inputs) or rename the files",
        field="cameras",
    )


def select_cameras(all_names: Sequence[str], wanted: Sequence[str], calib_path) -> list[str]:
    """Resolve a selection of camera names against the calibration (exact, then normalised)."""
    all_names = list(all_names)
    keys = {}
    for n in all_names:
        keys.setdefault(normalise_name(n), []).append(n)
    out = []
    for w in wanted:
        if w in all_names:
            out.append(w)
            continue
        hits = keys.get(normalise_name(w), [])
        if len(hits) != 1:
            raise InputError(
                f"camera {w!r} is not in the calibration {calib_path} (cameras: {all_names})", field="cameras"
            )
        out.append(hits[0])
    if len(set(out)) != len(out):
        raise InputError(f"the camera selection names a camera twice: {list(wanted)}", field="cameras")
    return out


def pick_sources(cams: Sequence[str], srcs: Sequence[str]) -> tuple[list[tuple[str, int]], str]:
    """More sources than selected cameras: the sources must be found by name."""
    keys = [normalise_name(s) for s in srcs]
    pairs = []
    for c in cams:
        k = normalise_name(c)
        hits = [j for j, s in enumerate(keys) if s == k]
        if len(hits) != 1:
            raise InputError(
                f"cannot tell which of the inputs {list(srcs)} is camera {c} "
                f"(selected cameras {list(cams)}): give one input per selected camera",
                field="cameras",
            )
        pairs.append((c, hits[0]))
    log.info("using %d of the %d inputs (by name): %s", len(pairs), len(srcs), [srcs[j] for _, j in pairs])
    return pairs, "name"


def parse_camera_selection(cameras) -> list[str] | None:
    """A camera selection as a list of names: None (all cameras), a list, or a comma-separated string.

    Names are stripped of blanks. An empty selection or an empty name (``""``,
    ``","``, ``["cam1", ""]``) is an :class:`InputError` (``field="cameras"``),
    not "all cameras": it is a typo or an empty shell variable.
    """
    if cameras is None:
        return None
    given = cameras
    names = [c.strip() for c in cameras.split(",")] if isinstance(cameras, str) else [str(c).strip() for c in cameras]
    if not names or not all(names):
        raise InputError(
            f"empty camera name in the camera selection {given!r}: name the cameras to use, "
            "or give no selection for all cameras",
            field="cameras",
        )
    return names


def _source_identity(spec) -> tuple:
    """What makes two sources the same: the camera index, or the file (links and relative paths resolved)."""
    if isinstance(spec, int) or (isinstance(spec, str) and spec.strip().isdigit()):
        return ("live", int(spec))
    try:
        st = os.stat(spec)
    except OSError:
        return ("path", os.path.realpath(spec))
    return ("file", st.st_dev, st.st_ino)


def check_distinct_sources(sources: Mapping[str, object], field: str = "videos", what: str = "cameras") -> None:
    """:class:`InputError` when one file, folder or camera index is given twice.

    ``sources`` maps labels (camera names, or input positions with
    ``what="inputs"``) to their source (path or camera index).
    """
    seen: dict[tuple, str] = {}
    for label, spec in sources.items():
        key = _source_identity(spec)
        if key in seen:
            raise InputError(f"the same input {spec} is given for {what} {seen[key]} and {label}", field=field)
        seen[key] = label
