"""``ambicap kinematics RUN_DIR``: OpenSim scaling and inverse kinematics of a run's markers.

Model
-----
:func:`build_model` builds an OpenSim model of ambicap's body (:class:`~ambicap.body.BodyDimensions`)
with the OpenSim API: the bodies and joints of ambicap's model, plus the joints that OpenSim's
full-body models have and ambicap's rigid torso and feet lack (lumbar, neck, ankles), each named as in
Pose2Sim's and OpenSim's gait models (Rajagopal et al. 2016; ``Model_Pose2Sim.osim``) so that the
joint angles read as theirs do:

=============  ============  =============================================================  ==================
body           parent        joint, coordinates (positive)                                  ambicap
=============  ============  =============================================================  ==================
pelvis         ground        ``pelvis_tilt`` (back), ``pelvis_list``, ``pelvis_rotation``   root (mid-hip)
                             (to the left), ``pelvis_tx/ty/tz``
torso          pelvis        ``lumbar_extension``, ``lumbar_bending``, ``lumbar_rotation``  torso (rigid on
                             (at the mid-hip point), locked at 0: the pelvis's markers     the root)
                             (the hips, the mid-hip) lie on a line and cannot tell its
                             tilt from the trunk's
head           torso         ``neck_flexion``, ``neck_bending``, ``neck_rotation``          head
humerus_r/l    torso         ``arm_flex``, ``arm_add``, ``arm_rot`` (internal)              upper arms
radius_r/l     humerus       ``elbow_flex``                                                 forearm and hand
femur_r/l      pelvis        ``hip_flexion``, ``hip_adduction``, ``hip_rotation``           thighs
                             (internal)
tibia_r/l      femur         ``knee_angle`` (flexion positive)                              shins
calcn_r/l      tibia         ``ankle_angle`` (dorsiflexion)                                 feet
=============  ============  =============================================================  ==================

Body frames are OpenSim's: X forward, Y up, Z to the subject's right. The markers are those of
``--marker-names pose2sim`` (:data:`ambicap.io.pose2sim.POSE2SIM_NAMES`) at the places where
:func:`ambicap.io.pose2sim.marker_points` puts them on ambicap's body (the joint centres, the top of
the head, the nose, the flat foot's heel and toes), so that a run's markers fit the model exactly when
the body is the template scaled to the subject. The masses follow Winter's segment fractions
(*Biomechanics and Motor Control of Human Movement*, table 4.1) of ``mass`` (kg).

Pipeline (:func:`kinematics`)
-----------------------------
1. The generic model: ambicap's template scaled to the stature (``run.json``'s ``model.size.height_m``,
   or ``height``), written as ``kinematics/generic.osim``.
2. Scaling (OpenSim's ``ScaleTool``, measurement-based, no marker placement: the markers are defined
   by the model): each body is scaled by the ratio of a marker distance in the data to the same
   distance on the model (pelvis: the hips; torso: hip to neck, and the shoulders across; head: neck
   to the top of the head; arms, forearms, thighs, shins: the joints; feet: heel to big toe). The data's
   distances are those of one frame, the one whose distances are closest to their medians over the run
   (``ScaleTool`` averages the marker positions over its time range, which on a moving subject would
   shorten every limb). Writes ``kinematics/<name>_scaled.osim``. OpenSim's ``ScaleTool.run()``
   returns False even when it has written the model: the file is checked, not the value.
3. Inverse kinematics (OpenSim's ``InverseKinematicsSolver``, as its ``InverseKinematicsTool`` runs it,
   with a restart from the standing pose where a frame fits badly, :func:`solve_ik`) of every frame of the
   TRC, every marker of weight 1 but the nose (0.2: placed by the model, it only turns the head), every
   coordinate clamped to its range: ``kinematics/<name>.mot`` (joint angles in degrees) and
   ``kinematics/<name>_ik_marker_errors.sto`` (per frame the total squared error, the RMS and the largest
   marker error, m).

A run whose TRC was written with ambicap's names (``--marker-names ambicap``, the default) is
converted first: its markers are placed from ``states.csv`` and ``run.json``'s body dimensions
(:func:`ambicap.io.pose2sim.marker_points`, the model's feet) into ``kinematics/markers.trc``.
Errors are one line (:class:`KinematicsError`): OpenSim not installed (with the install line), a run
without TRC, a marker set that does not fit the model (names missing), the upper-body model (no legs).
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ambicap.body import BodyDimensions, BodyModel
from ambicap.body.dimensions import DEFAULT_DIMENSIONS
from ambicap.io.pose2sim import (
    POSE2SIM_NAMES,
    marker_points,
)

from .opensim_model import INSTALL_HINT, KinematicsError, build_model, model_markers, require_opensim

log = logging.getLogger("ambicap")

__all__ = [
    "INSTALL_HINT",
    "KinematicsError",
    "KinematicsResult",
    "build_model",
    "kinematics",
    "model_markers",
    "require_opensim",
]

#: the marker weights of the inverse kinematics (1 where not named)
IK_WEIGHTS = {"Nose": 0.2}

#: scaling measurements: name -> (marker pairs, bodies, axes)
MEASUREMENTS: tuple[tuple[str, tuple[tuple[str, str], ...], tuple[str, ...], str], ...] = (
    ("pelvis", (("RHip", "LHip"),), ("pelvis",), "X Y Z"),
    ("torso", (("Hip", "Neck"),), ("torso",), "X Y"),
    ("shoulders", (("RShoulder", "LShoulder"),), ("torso",), "Z"),
    ("head", (("Neck", "Head"),), ("head",), "X Y Z"),
    ("humerus", (("RShoulder", "RElbow"), ("LShoulder", "LElbow")), ("humerus_r", "humerus_l"), "X Y Z"),
    ("radius", (("RElbow", "RWrist"), ("LElbow", "LWrist")), ("radius_r", "radius_l"), "X Y Z"),
    ("femur", (("RHip", "RKnee"), ("LHip", "LKnee")), ("femur_r", "femur_l"), "X Y Z"),
    ("tibia", (("RKnee", "RAnkle"), ("LKnee", "LAnkle")), ("tibia_r", "tibia_l"), "X Y Z"),
    ("foot", (("RHeel", "RBigToe"), ("LHeel", "LBigToe")), ("calcn_r", "calcn_l"), "X Y Z"),
)

#: the joint angles of the benchmark and the summary, as named in the ``.mot``
MAIN_COORDINATES = (
    "pelvis_rotation",
    "hip_flexion_r",
    "hip_flexion_l",
    "hip_adduction_r",
    "hip_adduction_l",
    "knee_angle_r",
    "knee_angle_l",
    "ankle_angle_r",
    "ankle_angle_l",
    "arm_flex_r",
    "arm_flex_l",
    "arm_add_r",
    "arm_add_l",
    "elbow_flex_r",
    "elbow_flex_l",
)


@dataclass
class KinematicsResult:
    """What :func:`kinematics` wrote and measured.

    out_dir : ``RUN_DIR/kinematics``; scaled_model, motion, marker_errors : the files;
    height_m : the stature the generic model was scaled to; scaled_height_m : the scaled model's
    (top of the head above the soles, standing); mass_kg ; frames : IK frames;
    rms_error_m : mean over frames of the per-frame RMS marker error; max_error_m : largest marker error.
    """

    out_dir: Path
    scaled_model: Path
    motion: Path
    marker_errors: Path
    height_m: float
    scaled_height_m: float
    mass_kg: float
    frames: int
    rms_error_m: float
    max_error_m: float

    def as_dict(self) -> dict:
        return {k: str(v) if isinstance(v, Path) else v for k, v in self.__dict__.items()}


def read_trc_markers(path: Path) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Marker names, times ``(T,)`` s and positions ``(T, M, 3)`` (as written, NaN where missing) of a TRC."""
    from ambicap.io.outputs import read_trc

    _, names, _, times, points = read_trc(path)
    return list(names), np.asarray(times, float), np.asarray(points, float)


def _static_frame(names: list[str], points: np.ndarray) -> int:
    """The frame whose scaling distances are closest to their medians over the frames with every marker."""
    idx = {n: i for i, n in enumerate(names)}
    pairs = [p for _, ps, _, _ in MEASUREMENTS for p in ps]
    dist = np.stack([np.linalg.norm(points[:, idx[a]] - points[:, idx[b]], axis=-1) for a, b in pairs], axis=1)
    full = np.isfinite(points).all(axis=(1, 2))
    if not full.any():
        raise KinematicsError("no frame of the TRC has every marker: the model cannot be scaled")
    med = np.median(dist[full], axis=0)
    dev = np.where(full, np.abs(dist / med - 1).mean(axis=1), np.inf)
    return int(np.argmin(dev))


def _scale_setup(generic: Path, trc: Path, t: float, mass: float, height_mm: float, out: Path) -> str:
    """The ScaleTool's setup (XML) of one instant ``t`` of ``trc``, measurement-based, no marker placement."""
    meas = []
    for name, pairs, bodies, axes in MEASUREMENTS:
        mp = "".join(f"<MarkerPair><markers> {a} {b}</markers></MarkerPair>" for a, b in pairs)
        bs = "".join(f'<BodyScale name="{b}"><axes> {axes}</axes></BodyScale>' for b in bodies)
        meas.append(
            f'<Measurement name="{name}"><apply>true</apply><MarkerPairSet><objects>{mp}</objects></MarkerPairSet>'
            f"<BodyScaleSet><objects>{bs}</objects></BodyScaleSet></Measurement>"
        )
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ScaleTool name="scale">
    <mass>{mass}</mass>
    <height>{height_mm}</height>
    <GenericModelMaker><model_file>{generic}</model_file></GenericModelMaker>
    <ModelScaler>
      <apply>true</apply>
      <scaling_order> measurements</scaling_order>
      <MeasurementSet><objects>{"".join(meas)}</objects></MeasurementSet>
      <marker_file>{trc}</marker_file>
      <time_range> {t} {t}</time_range>
      <preserve_mass_distribution>true</preserve_mass_distribution>
      <output_model_file>{out}</output_model_file>
    </ModelScaler>
    <MarkerPlacer><apply>false</apply></MarkerPlacer>
  </ScaleTool>
</OpenSimDocument>
"""


@contextlib.contextmanager
def _quiet_stdout():
    """OpenSim's tools print the model's summary to the process's standard output: sent to /dev/null."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _standing_height(osim, model_path: Path) -> float:
    """Top of the head above the soles (m) of a model standing in its zero pose."""
    model = osim.Model(str(model_path))
    state = model.initSystem()
    ms = model.getMarkerSet()

    def y(name):
        return ms.get(name).getLocationInGround(state).get(1)

    generic = model_markers(DEFAULT_DIMENSIONS)
    # the heel sits half an ankle height above the sole: that height, scaled with the foot
    heel_above_sole = 0.5 * DEFAULT_DIMENSIONS.ankle_height
    foot = abs(generic["RBigToe"][1][0] - generic["RHeel"][1][0])
    here = abs(ms.get("RBigToe").get_location().get(0) - ms.get("RHeel").get_location().get(0))
    return float(y("Head") - y("RHeel") + heel_above_sole * here / foot)


def _markers_from_states(run_dir: Path, out: Path) -> Path:
    """``out`` (a TRC of the ``pose2sim`` markers) from the run's ``states.csv`` and ``run.json``'s body."""
    from ambicap.io.outputs import TrcWriter
    from ambicap.io.tables import read_states_csv

    run = json.loads((run_dir / "run.json").read_text())
    dims = BodyDimensions.from_dict(run["model"]["dimensions"])
    model = BodyModel(dims, run["model"].get("kind", "full"))
    frames, times, states, _ = read_states_csv(run_dir / "states.csv")
    fps = float(run.get("inputs", {}).get("fps") or run.get("fps") or 30.0)
    ok = np.isfinite(states).all(axis=1)
    pts = np.full((len(states), len(POSE2SIM_NAMES), 3), np.nan)
    if ok.any():
        pts[ok] = marker_points("pose2sim", model, states[ok])
    with TrcWriter(out, fps, marker_names=POSE2SIM_NAMES) as w:
        for f, t, p in zip(frames, times, pts):
            w.write(int(f), float(t), None if not np.isfinite(p).all() else p)
    return out


def run_trc(run_dir: Path) -> Path:
    """The TRC of a run folder (``*.trc``, ``ambicap.trc`` first), or :class:`KinematicsError`."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise KinematicsError(f"{run_dir}: not a folder")
    found = sorted(run_dir.glob("*.trc"), key=lambda p: (p.name != "ambicap.trc", p.name))
    if not found:
        raise KinematicsError(f"{run_dir}: no TRC file (a run of ambicap track writes ambicap.trc)")
    return found[0]


def _stature(run_dir: Path) -> float | None:
    meta = run_dir / "run.json"
    if not meta.is_file():
        return None
    try:
        size = json.loads(meta.read_text()).get("model", {}).get("size", {})
    except ValueError:
        return None
    h = size.get("stature_m", size.get("height_m"))
    return float(h) if h else None


def kinematics(
    run_dir,
    height: float | None = None,
    mass: float = 70.0,
    trc: Path | None = None,
    out_dir: Path | None = None,
    progress: bool = True,
) -> KinematicsResult:
    """Scale the model to a run and solve its inverse kinematics (module docstring); returns the result.

    run_dir : a run folder of ``ambicap track`` (its TRC, ``run.json``); height : stature (m), default
    ``run.json``'s; mass : kg; trc : another TRC to use (its markers: :data:`POSE2SIM_NAMES`);
    out_dir : default ``run_dir/kinematics``.
    """
    from tqdm import tqdm

    osim = require_opensim()
    run_dir = Path(run_dir)
    trc_path = Path(trc) if trc is not None else run_trc(run_dir)
    if not trc_path.is_file():
        raise KinematicsError(f"{trc_path}: no such TRC file")
    if height is None:
        height = _stature(run_dir)
        if height is None:
            raise KinematicsError(f"{run_dir}: run.json gives no stature; give --height")
    if not 0.5 < height < 2.6:
        raise KinematicsError(f"--height {height:g}: expected a stature of 0.5-2.6 m")
    if not mass > 0:
        raise KinematicsError(f"--mass {mass:g}: expected a positive mass in kg")
    out = Path(out_dir) if out_dir is not None else run_dir / "kinematics"
    out.mkdir(parents=True, exist_ok=True)
    names, times, points = read_trc_markers(trc_path)
    if set(names) != set(POSE2SIM_NAMES):
        if set(names) >= {"pelvis", "head"} and (run_dir / "states.csv").is_file() and (run_dir / "run.json").is_file():
            log.info("%s has ambicap's marker names: the pose2sim markers are placed from states.csv", trc_path.name)
            trc_path = _markers_from_states(run_dir, out / "markers.trc")
            names, times, points = read_trc_markers(trc_path)
        else:
            missing = sorted(set(POSE2SIM_NAMES) - set(names))
            raise KinematicsError(
                f"{trc_path}: its markers do not fit the model (missing {', '.join(missing[:6])}"
                f"{' ...' if len(missing) > 6 else ''}); write it with ambicap track --marker-names pose2sim"
            )
    legs = [names.index(n) for n in ("RKnee", "LKnee", "RAnkle", "LAnkle")]
    if not np.isfinite(points[:, legs]).any():
        raise KinematicsError(f"{trc_path}: no leg markers (an upper-body run): the model needs the whole body")
    stem = trc_path.stem if trc_path.name != "markers.trc" else "ambicap"
    with tqdm(total=3, desc="kinematics", unit="step", disable=not progress) as bar:
        return _scale_and_solve(osim, out, stem, trc_path, names, times, points, height, mass, bar)


def _scale_and_solve(osim, out, stem, trc_path, names, times, points, height, mass, bar) -> KinematicsResult:
    """Steps 1-3 of the module docstring on a TRC of the model's markers; ``bar`` counts the three."""
    generic = out / "generic.osim"
    build_model(DEFAULT_DIMENSIONS.scaled(height), mass, name="ambicap_generic").printToXML(str(generic))
    k = _static_frame(names, points)
    scaled = out / f"{stem}_scaled.osim"
    scaled.unlink(missing_ok=True)
    setup = out / "scale_setup.xml"
    # OpenSim reads the setup's paths relative to the setup file's folder, absolute ones too
    rel = {p: os.path.relpath(p.resolve(), out.resolve()) for p in (generic, trc_path, scaled)}
    setup.write_text(_scale_setup(rel[generic], rel[trc_path], float(times[k]), mass, 1e3 * height, rel[scaled]))
    osim.Logger.setLevelString("error")
    with _quiet_stdout():
        osim.ScaleTool(str(setup)).run()  # returns False even when it wrote the model: the file says
    if not scaled.is_file():
        raise KinematicsError(f"OpenSim's scaling wrote no model ({scaled}): see {setup.name} beside it")
    bar.update(1)

    motion = out / f"{stem}.mot"
    errors_src = out / f"{stem}_ik_marker_errors.sto"
    valid = np.isfinite(points).any(axis=(1, 2))
    motion.unlink(missing_ok=True)
    with _quiet_stdout():
        solve_ik(osim, scaled, trc_path, times[valid], motion, errors_src)
    if not motion.is_file():
        raise KinematicsError(f"OpenSim's inverse kinematics wrote no motion ({motion})")
    bar.update(1)
    rms, mx = _marker_error_summary(errors_src)
    result = KinematicsResult(
        out_dir=out,
        scaled_model=scaled,
        motion=motion,
        marker_errors=errors_src,
        height_m=float(height),
        scaled_height_m=_standing_height(osim, scaled),
        mass_kg=float(mass),
        frames=int(np.sum(valid)),
        rms_error_m=rms,
        max_error_m=mx,
    )
    (out / "kinematics.json").write_text(json.dumps(result.as_dict(), indent=2) + "\n")
    bar.update(1)
    return result


#: a frame whose largest marker error is above this (m) is solved again from the standing pose
RESTART_ERROR_M = 0.04


def solve_ik(osim, model_path: Path, trc: Path, times: np.ndarray, motion: Path, errors: Path) -> None:
    """OpenSim's inverse kinematics of ``trc`` at ``times`` (s): ``motion`` (.mot, degrees) and ``errors`` (.sto).

    Each frame starts from the previous frame's solution, as OpenSim's ``InverseKinematicsTool`` does;
    a frame whose largest marker error is above :data:`RESTART_ERROR_M` is also solved from the standing
    pose (the pelvis kept) and the better of the two is kept. A warm start alone stays in the wrong twin
    of an arm once its elbow has passed straight (the twist flips 180 degrees there), a 27 degree error
    over 24 frames of a dance, and never comes back.
    """
    model = osim.Model(str(model_path))
    state = model.initSystem()
    weights = osim.SetMarkerWeights()
    for n in POSE2SIM_NAMES:
        weights.cloneAndAppend(osim.MarkerWeight(n, IK_WEIGHTS.get(n, 1.0)))
    mref = osim.MarkersReference(str(trc), weights)
    solver = osim.InverseKinematicsSolver(model, mref, osim.SimTKArrayCoordinateReference(), math.inf)
    solver.setAccuracy(1e-5)
    coords = model.getCoordinateSet()
    names = [coords.get(i).getName() for i in range(coords.getSize())]
    rotational = [coords.get(i).getMotionType() == 1 for i in range(coords.getSize())]
    free = [i for i, n in enumerate(names) if not n.startswith("pelvis_") and not coords.get(i).getLocked(state)]

    def values() -> np.ndarray:
        return np.array([coords.get(i).getValue(state) for i in range(len(names))])

    def frame_errors() -> tuple[float, float, float]:
        e = osim.SimTKArrayDouble()
        solver.computeCurrentMarkerErrors(e)
        v = np.array([e.getElt(i) for i in range(e.size())])
        v = v[np.isfinite(v)]
        if not len(v):
            return float("nan"), float("nan"), float("nan")
        return float(np.sum(v**2)), float(np.sqrt(np.mean(v**2))), float(np.max(v))

    rows, err_rows = [], []
    for k, t in enumerate(times):
        state.setTime(float(t))
        if k == 0:
            solver.assemble(state)
        else:
            solver.track(state)
        err = frame_errors()
        if err[2] > RESTART_ERROR_M:
            kept = values()
            for i in free:
                coords.get(i).setValue(state, 0.0, False)
            model.assemble(state)
            solver.assemble(state)
            again = frame_errors()
            if again[0] < err[0]:
                err = again
            else:
                for i, q in enumerate(kept):
                    coords.get(i).setValue(state, float(q), False)
                model.realizePosition(state)
        q = values()
        rows.append([float(t)] + [math.degrees(v) if r else v for v, r in zip(q, rotational)])
        err_rows.append([float(t), *err])
    _write_sto(motion, "ambicap IK", ["time", *names], np.array(rows), in_degrees=True)
    _write_sto(
        errors,
        "ambicap IK marker errors",
        ["time", "total_squared_error", "marker_error_RMS", "marker_error_max"],
        np.array(err_rows),
    )


def _write_sto(path: Path, name: str, columns: list[str], values: np.ndarray, in_degrees: bool = False) -> None:
    """An OpenSim storage file (``.mot`` / ``.sto``, version 1) of ``values`` ``(T, K)``."""
    head = [name, "version=1", f"nRows={len(values)}", f"nColumns={len(columns)}"]
    head.append(f"inDegrees={'yes' if in_degrees else 'no'}")
    lines = head + ["endheader", "\t".join(columns)]
    lines += ["\t".join(f"{v:.8g}" for v in row) for row in values]
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)


def read_sto(path: Path) -> tuple[list[str], np.ndarray]:
    """Column names and values ``(T, K)`` of an OpenSim ``.sto``/``.mot`` table (after ``endheader``)."""
    lines = Path(path).read_text().splitlines()
    end = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader")
    cols = lines[end + 1].split("\t")
    vals = np.array([[float(v) for v in ln.split("\t")] for ln in lines[end + 2 :] if ln.strip()])
    return [c.strip() for c in cols], vals.reshape(-1, len(cols))


def _marker_error_summary(path: Path) -> tuple[float, float]:
    if not path.is_file():
        return float("nan"), float("nan")
    cols, vals = read_sto(path)
    rms = vals[:, cols.index("marker_error_RMS")] if "marker_error_RMS" in cols else np.full(1, np.nan)
    mx = vals[:, cols.index("marker_error_max")] if "marker_error_max" in cols else np.full(1, np.nan)
    return float(np.nanmean(rms)), float(np.nanmax(mx))
