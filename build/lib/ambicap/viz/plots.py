"""Plot of a tracking run: ``trajectories.png``, the 3D skeleton at a few instants, head and hand paths, a top view.

Drawn with matplotlib's object API on an Agg canvas (no display, no global
pyplot state), so that it runs in threads and on headless machines.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ambicap.body.keypoints import BONES, KEYPOINT_INDEX, KEYPOINTS

__all__ = ["plot_trajectories"]


def plot_trajectories(
    joints: np.ndarray, times: np.ndarray, path, n_instants: int = 5, title: str | None = None
) -> Path:
    """Write ``trajectories.png``: the 3D skeleton at a few instants, head and hand paths, a top view.

    Parameters
    ----------
    joints : (T, 17, 3) keypoints (m, world, Z up); NaN rows (frames without an estimate) are skipped.
    times : (T,) time stamps (s).
    path : output PNG.
    n_instants : number of skeletons drawn, evenly spaced over the valid frames.
    title : figure title.

    Returns
    -------
    Path of the written file. Left limbs are orange, right limbs blue, the
    centre line grey; axes in metres.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    J = np.asarray(joints, float)
    t = np.asarray(times, float)
    if J.ndim != 3 or J.shape[1:] != (len(KEYPOINTS), 3):
        raise ValueError(f"joints must have shape (T, {len(KEYPOINTS)}, 3), got {J.shape}")
    if t.shape != (len(J),):
        raise ValueError(f"times must have shape ({len(J)},), got {t.shape}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    valid = np.flatnonzero(np.isfinite(J[:, KEYPOINT_INDEX["pelvis"]]).all(axis=1))
    fig = Figure(figsize=(13, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    axp = fig.add_subplot(1, 3, 2, projection="3d")
    axt = fig.add_subplot(1, 3, 3)
    colour = lambda a, b: "tab:orange" if "l_" in a[:2] + b[:2] else ("tab:blue" if "r_" in a[:2] + b[:2] else "0.4")  # noqa: E731
    tracks = {"head": "k", "l_hand": "tab:orange", "r_hand": "tab:blue"}
    if len(valid):
        inst = valid[np.unique(np.linspace(0, len(valid) - 1, max(1, n_instants)).round().astype(int))]
        for k, f in enumerate(inst):
            alpha = 0.35 + 0.65 * (k + 1) / len(inst)
            for a, b in BONES:
                p, q = J[f, KEYPOINT_INDEX[a]], J[f, KEYPOINT_INDEX[b]]
                if np.all(np.isfinite(p)) and np.all(np.isfinite(q)):
                    ax3.plot(*np.stack([p, q]).T, color=colour(a, b), alpha=alpha, lw=2)
            ax3.text(*J[f, KEYPOINT_INDEX["head"]] + [0, 0, 0.15], f"{t[f]:.2f} s", fontsize=7, ha="center")
        for name, c in tracks.items():
            P = J[:, KEYPOINT_INDEX[name]]
            axp.plot(*P.T, color=c, lw=1.2, label=name)
            axt.plot(P[:, 0], P[:, 1], color=c, lw=1.2, label=name)
        axt.plot(J[:, 0, 0], J[:, 0, 1], color="0.5", lw=1, ls="--", label="pelvis")
        pts = J[valid].reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        lo, hi = pts.min(0), pts.max(0)
        mid, half = (lo + hi) / 2, max(0.5, float((hi - lo).max()) / 2 + 0.1)
        for ax in (ax3, axp):
            ax.set_xlim(mid[0] - half, mid[0] + half)
            ax.set_ylim(mid[1] - half, mid[1] + half)
            ax.set_zlim(max(0.0, mid[2] - half) if lo[2] >= 0 else mid[2] - half, mid[2] + half)
    else:
        ax3.text2D(0.5, 0.5, "no frame estimated", transform=ax3.transAxes, ha="center")
    for ax, name in ((ax3, "skeleton at a few instants"), (axp, "head and hand paths")):
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_title(name, fontsize=10)
    axt.set_xlabel("x (m)")
    axt.set_ylabel("y (m)")
    axt.set_aspect("equal", adjustable="datalim")
    axt.set_title("top view", fontsize=10)
    axt.grid(alpha=0.3)
    if len(valid):
        axt.legend(fontsize=8, loc="best")
    fig.suptitle(title or f"{len(valid)} of {len(J)} frames estimated (left orange, right blue)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path)
    return path
