"""Compile the numba kernels before the first tracked frame, once per installation.

numba compiles a kernel at its first call and caches the machine code beside its source
(``cache=True``); a first run on a fresh install otherwise compiles inside its first tracked
frames, so its frame rate is the compiler's (docs/decisions/speed.md, "Kernels compiled before
the first frame"). :func:`ensure_compiled` tracks a few frames of a tiny rendered scene with every
default stage (the paper's cues, and a keypoint detector that gives the projected truth, so the
learned cue's kernels compile too) when the kernels' sources have changed since it last did, and
then leaves a marker in ambicap's cache folder (:func:`ambicap._sobol.cache_dir`). The marker's
name is a hash of what numba's own cache is keyed on (each kernel module's path, size and
modification time, the numba and Python versions), so a new clone or an edited kernel warms up
again. With ``AMBICAP_CACHE_DIR=""`` nothing is remembered and nothing is warmed up.
"""

from __future__ import annotations

import hashlib
import logging
import platform
import tempfile
import time
from pathlib import Path

import numpy as np

log = logging.getLogger("ambicap")

__all__ = ["ensure_compiled", "warm_marker"]

_PACKAGE = Path(__file__).resolve().parent.parent
_busy = False  # the warm-up's own tracking run must not warm up again


def _kernel_modules() -> list[Path]:
    """The package's modules that hold numba kernels (they import numba)."""
    out = []
    for path in sorted(_PACKAGE.rglob("*.py")):
        try:
            text = path.read_text(encoding="utf-8")
        except OSError:
            continue
        if path.parent.name != "app" and ("import numba" in text or "from numba" in text):
            out.append(path)
    return out


def warm_marker() -> Path | None:
    """The marker file of the current kernels, or None when the cache folder is switched off."""
    from ambicap._sobol import cache_dir

    folder = cache_dir()
    if folder is None:
        return None
    import numba

    h = hashlib.sha256(f"{numba.__version__} {platform.python_version()} {_PACKAGE}".encode())
    for path in _kernel_modules():
        st = path.stat()
        h.update(f"{path} {st.st_size} {st.st_mtime_ns}".encode())
    return folder / f"kernels-{h.hexdigest()[:20]}.warm"


class _TruthDetector:
    """One camera's keypoint detector that returns the scene's projected ground truth, frame after frame."""

    def __init__(self, camera, joints: np.ndarray):
        from ambicap.cameras import CameraRig
        from ambicap.cues.keypoints2d import project_keypoints

        self._size = (camera.width, camera.height)
        self._dets = [project_keypoints(CameraRig([camera]), j)[0] for j in joints]
        self._i = 0

    def detect(self, image):
        det = self._dets[min(self._i, len(self._dets) - 1)]
        self._i += 1
        if det is None:
            return None
        h, w = image.shape[:2]
        det = det.scaled(w / self._size[0], h / self._size[1])  # the front end's working size
        det.mask = np.zeros((h, w), np.float32)
        return det


def _warm_up(track, frames: int = 6) -> None:
    """Track (with ``track``, :func:`ambicap.app.track`) ``frames`` frames of a small two-camera scene, with the
    paper's and the learned cue's code paths, in a scratch folder."""
    from ambicap.body import BodyModel
    from ambicap.io import open_inputs
    from ambicap.io.scene import read_joints_csv
    from ambicap.synth.scene import SceneConfig, generate_scene
    from ambicap.tracker import TrackerConfig

    model = BodyModel()
    x = model.default_state()
    states = np.repeat(x[None], frames, axis=0)
    states[:, 0] += np.linspace(0.0, 0.1, frames)  # a small walk: the dynamics and refinement move
    with tempfile.TemporaryDirectory() as tmp:
        cfg = SceneConfig(n_cameras=2, size=(320, 240), seed=0)
        scene = generate_scene(states, model, 25.0, Path(tmp) / "scene", cfg, progress=False)
        _, _, joints = read_joints_csv(Path(scene) / "groundtruth" / "joints.csv")
        inp = open_inputs(scene=scene)
        try:
            # both cue paths: a kernel whose optional argument is None in one and an array in the other
            # is compiled once for each
            for mode in ("paper", "both"):
                dets = [_TruthDetector(inp.rig[name], joints) for name in inp.camera_names]
                track(
                    inp,
                    Path(tmp) / mode,
                    TrackerConfig(subject_height=model.dimensions.height),  # no size estimate of 6 frames to warn of
                    no_video=True,
                    progress=False,
                    cues=mode,
                    detector=dets if mode == "both" else None,
                )
                inp.close()
                inp = open_inputs(scene=scene)
        finally:
            inp.close()


def ensure_compiled(track) -> float | None:
    """Compile (or load) the kernels now if this installation has not yet; the seconds it took, or None.

    ``track`` is :func:`ambicap.app.track` (given by it: this module does not import the run loop).
    """
    global _busy
    if _busy:
        return None
    try:
        marker = warm_marker()
    except Exception:  # an unreadable source tree: the kernels compile in the run, as before
        return None
    if marker is None or marker.exists():
        return None
    log.info("compiling ambicap's kernels (once per installation; about a minute on two cores)...")
    t0 = time.perf_counter()
    _busy = True
    try:
        _warm_up(track)
    except Exception as exc:  # the warm-up is a convenience: the run compiles what it needs instead
        log.warning(
            "the kernels' warm-up failed (%s: %s); they compile during the first frames", type(exc).__name__, exc
        )
        return None
    finally:
        _busy = False
    seconds = time.perf_counter() - t0
    try:
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text(f"warmed up in {seconds:.1f} s\n")
    except OSError:
        pass  # an unwritable cache only means the next run warms up again (quickly: numba's cache is there)
    log.info("kernels ready in %.1f s", seconds)
    return seconds
