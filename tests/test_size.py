"""Body-size estimate: the top of the head in one view, over frames, and the pipeline's sizing of its model."""

import cv2
import numpy as np
import pytest

from ambicap import TrackerConfig
from ambicap.app.track import open_for_tracking
from ambicap.body import DEFAULT_DIMENSIONS, BodyModel
from ambicap.body.size import (
    HEAD_CENTRE_RATIO,
    SizeEstimator,
    SizeParams,
    frame_top_height,
    head_top_height,
    upright_cluster,
)
from ambicap.cameras import Camera, CameraRig
from ambicap.cues import CueConfig
from ambicap.pipeline import Pipeline, ReplayingInput
from ambicap.synth.scene import SceneConfig, generate_scene, subject_dimensions

SIZE = (640, 480)


def camera(azimuth_deg: float, name: str = "cam") -> Camera:
    a = np.radians(azimuth_deg)
    return Camera.look_at(name, (3.5 * np.cos(a), 3.5 * np.sin(a), 2.5), (0, 0, 1.0), fov=np.radians(60.0), size=SIZE)


def box_silhouette(cam: Camera, boxes) -> np.ndarray:
    """(H, W) silhouette of axis-aligned boxes ``(x0, x1, y0, y1, z0, z1)``, m: the convex hull of each's corners."""
    sil = np.zeros((cam.height, cam.width), np.uint8)
    for x0, x1, y0, y1, z0, z1 in boxes:
        corners = np.array([(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)
        uv = cam.project(corners)
        cv2.fillConvexPoly(sil, cv2.convexHull(np.round(uv).astype(np.int32)), 1)
    return sil.astype(np.float32)


BODY = (-0.12, 0.12, -0.2, 0.2, 0.0, 1.45)  # torso and legs
HEAD = (-0.09, 0.09, -0.09, 0.09, 1.45, 1.70)  # the top of the head at 1.70 m
HEAD_CENTRE = np.array([0.0, 0.0, 1.58])


def test_top_of_the_head_in_one_view():
    for az in (0.0, 60.0, 150.0):
        cam = camera(az)
        z = head_top_height(box_silhouette(cam, [BODY, HEAD]), cam, HEAD_CENTRE)
        # the box's near top edge seen from above back-projects a little above 1.70 (module docstring)
        assert z == pytest.approx(1.70, abs=0.03)


def test_raised_hand_apart_from_the_head_is_not_the_top():
    cam = camera(0.0)
    beside = (-0.05, 0.05, 0.25, 0.35, 1.3, 2.0)  # a raised arm beside the head, outside the head's column
    above = (-0.04, 0.04, -0.04, 0.04, 1.85, 1.95)  # a hand above the head, apart from it
    for extra in (beside, above):
        z = head_top_height(box_silhouette(cam, [BODY, HEAD, extra]), cam, HEAD_CENTRE)
        assert z == pytest.approx(1.70, abs=0.03)
    # an arm straight up against the head: the column runs on, no top
    arm = (-0.04, 0.04, -0.04, 0.04, 1.6, 2.3)
    assert head_top_height(box_silhouette(cam, [BODY, HEAD, arm]), cam, HEAD_CENTRE) is None


def test_no_top_without_the_head_on_the_silhouette():
    cam = camera(0.0)
    sil = box_silhouette(cam, [BODY, HEAD])
    assert head_top_height(np.zeros_like(sil), cam, HEAD_CENTRE) is None
    assert head_top_height(sil, cam, HEAD_CENTRE + (0.0, 1.5, 0.0)) is None  # a "head" off the person


def test_top_touching_the_border_gives_nothing():
    cam = Camera.look_at("low", (3.5, 0.0, 1.0), (0, 0, 1.0), fov=np.radians(40.0), size=SIZE)
    tall = (-0.09, 0.09, -0.09, 0.09, 1.45, 2.4)  # reaches out of the top of the image
    sil = box_silhouette(cam, [BODY, tall])
    assert sil[0].any()
    assert head_top_height(sil, cam, HEAD_CENTRE, SizeParams(max_above_m=2.0)) is None


def test_frame_median_and_implausible_tops():
    rig = CameraRig([camera(0.0, "a"), camera(90.0, "b"), camera(200.0, "c")])
    sils = [box_silhouette(c, [BODY, HEAD]) for c in rig]
    assert frame_top_height(sils, rig, HEAD_CENTRE) == pytest.approx(1.70, abs=0.03)
    assert frame_top_height([None, None, None], rig, HEAD_CENTRE) is None
    # the head hypothesis 1 cm under the top: "top" too close above it
    assert frame_top_height(sils, rig, np.array([0.0, 0.0, 1.69])) is None


def test_estimator_quantile_fallback_and_minimum():
    rig = CameraRig([camera(0.0, "a"), camera(90.0, "b")])
    est = SizeEstimator()
    assert est.estimate() is None
    sils = [box_silhouette(c, [BODY, HEAD]) for c in rig]
    for _ in range(4):
        est.add(sils, rig, HEAD_CENTRE)
    assert est.estimate() is None  # under min_frames
    bent = [
        box_silhouette(c, [(-0.12, 0.12, -0.2, 0.2, 0.0, 1.15), (-0.09, 0.09, -0.09, 0.09, 1.15, 1.40)]) for c in rig
    ]
    for _ in range(2):
        est.add(bent, rig, np.array([0.0, 0.0, 1.28]))  # a few bent frames do not pull the estimate down
    est.add(sils, rig, None)  # no head: ignored
    e = est.estimate()
    assert e is not None and e.source == "silhouette top" and e.n_frames == 6
    top = frame_top_height(sils, rig, HEAD_CENTRE)
    assert top == pytest.approx(1.70, abs=0.03)
    # the upright frames' top over the posture of a person in motion: a standing subject reads 1.5 % over
    assert e.height == pytest.approx(top / SizeParams().posture_prior, abs=1e-9)
    assert est.dimensions().height == pytest.approx(e.height)
    # without any silhouette top the head centre's height gives it
    heads = SizeEstimator()
    for _ in range(5):
        heads.add([None, None], rig, np.array([0.0, 0.0, 1.60]))
    e = heads.estimate()
    assert e is not None and e.source == "head centre"
    assert e.height == pytest.approx(1.60 / HEAD_CENTRE_RATIO / SizeParams().posture_prior)
    assert HEAD_CENTRE_RATIO == pytest.approx(0.935, abs=0.001)
    # an implausible height gives no estimate
    tiny = SizeEstimator()
    for _ in range(5):
        tiny.add([None, None], rig, np.array([0.0, 0.0, 0.3]))
    assert tiny.estimate() is None


def test_jumps_and_a_raised_hand_above_the_upright_tops_are_left_out():
    rng = np.random.default_rng(0)
    walking = 1.70 - 0.03 * rng.random(40)  # the head's top bobbing over a gait cycle
    bent = 1.30 + 0.2 * rng.random(10)
    jumps = np.array([1.86, 1.88, 1.90])  # a few frames in the air
    params = SizeParams()
    est = SizeEstimator(tops=list(np.concatenate([walking, bent, jumps])))
    e = est.estimate()
    assert e is not None and e.n_frames == 53
    expected = np.quantile(walking, params.quantile) / params.posture_prior
    assert e.height == pytest.approx(expected, abs=0.005)
    # without the cluster rule the jumps would set the stature 6 cm too tall
    loose = SizeEstimator(SizeParams(cluster_m=1.0), tops=est.tops).estimate()
    assert loose.height > expected + 0.05
    # a dance's spread of upright tops (10 cm) is kept as it is: no value is cut below its top
    spread = np.linspace(1.60, 1.70, 30)
    assert len(upright_cluster(spread, params.cluster_m, params.cluster_fraction)) == 30
    # a cluster needs 3 values at least: two tops above the rest are cut, whatever their share
    assert upright_cluster(np.array([1.5, 1.5, 1.5, 1.9, 1.9]), 0.06, 0.15).max() == 1.5


@pytest.fixture(scope="module")
def short_scene(tmp_path_factory):
    """A 1.55 m subject standing and swinging an arm, 8 frames, 2 cameras at 320x240."""
    dims = subject_dimensions("short")
    model = BodyModel(dims)
    x = np.tile(model.default_state(), (8, 1))
    x[:, model.dof_index["l_shoulder_flex"]] = np.linspace(0, 0.8, 8)
    cfg = SceneConfig(n_cameras=2, size=(320, 240), seed=3, noise_sigma=1.0, subject="short")
    return generate_scene(x, model, 25.0, tmp_path_factory.mktemp("size") / "s", cfg, progress=False)


def near_rendered_top(h: float) -> bool:
    """The renderer's head apex is the subject's stature (``BodyDimensions.height``); seen from 17 degrees above
    the head, the estimate reads a few mm over it (module docstring of ambicap.body.size)."""
    return abs(h - subject_dimensions("short").height) <= 0.03


def paper_cues(inp):
    """The paper's cues (the silhouettes size the body; the learned default sizes it from keypoint bones)."""
    return CueConfig(bayer=inp.bayer, fps=inp.fps, cues="paper")


def test_pipeline_sizes_its_model_from_the_clip(short_scene):
    inp, reopen = open_for_tracking(scene=short_scene)
    try:
        pipe = Pipeline.from_inputs(inp, TrackerConfig(), paper_cues(inp), reopen=reopen, size_frames=8)
    finally:
        inp.close()
    assert pipe.size_info["source"] == "estimated"
    assert pipe.size_info["method"] == "silhouette top"
    assert pipe.model.dimensions.height == pytest.approx(pipe.size_info["height_m"])
    assert near_rendered_top(pipe.model.dimensions.height)
    assert pipe.tracker.model is pipe.model
    # the stature is reported; the model is the top of the head in motion (here standing: the same top)
    assert pipe.size_info["height_m"] == pytest.approx(pipe.size_info["height_in_motion_m"])
    assert near_rendered_top(pipe.size_info["stature_m"])
    assert pipe.size_info["stature_m"] > pipe.size_info["height_m"]


def test_pipeline_can_track_with_the_stature(short_scene, monkeypatch):
    import ambicap.pipeline

    monkeypatch.setattr(ambicap.pipeline, "MODEL_HEIGHT", "stature")
    inp, reopen = open_for_tracking(scene=short_scene)
    try:
        pipe = Pipeline.from_inputs(inp, TrackerConfig(), paper_cues(inp), reopen=reopen, size_frames=8)
    finally:
        inp.close()
    assert pipe.model.dimensions.height == pytest.approx(pipe.size_info["stature_m"])
    assert pipe.size_info["height_m"] == pytest.approx(pipe.size_info["stature_m"])


def test_pipeline_subject_height_overrides(short_scene):
    inp, reopen = open_for_tracking(scene=short_scene)
    try:
        pipe = Pipeline.from_inputs(inp, TrackerConfig(subject_height=1.80), reopen=reopen)
    finally:
        inp.close()
    assert pipe.size_info == {"source": "subject_height", "height_m": 1.80}
    assert pipe.model.dimensions.height == pytest.approx(1.80)


def test_pipeline_sizes_from_oracle_cues(short_scene):
    from ambicap.cues.oracle import OracleCues

    inp, _ = open_for_tracking(scene=short_scene)
    try:
        source = OracleCues(short_scene / "groundtruth", noise_m=0.01, seed=0)
        pipe = Pipeline.from_inputs(inp, TrackerConfig(), cue_source=source, size_frames=8)
        first = pipe.cues({}, index=0).best.head  # the estimate used a copy: the noise draws start afresh
        again = OracleCues(short_scene / "groundtruth", noise_m=0.01, seed=0).for_rig(pipe.working_rig)
        assert np.allclose(first, again.process(index=0).best.head)
    finally:
        inp.close()
    assert pipe.size_info["source"] == "estimated"
    assert near_rendered_top(pipe.model.dimensions.height)


def test_live_input_is_sized_from_its_first_frames_read_ahead(short_scene):
    """Without reopen the size comes from the first frames, read ahead: the pipeline is sized when built,
    and iterating the wrapper still yields every frame, those read ahead first."""
    inp, _ = open_for_tracking(scene=short_scene)  # no reopen: sized from the first frames
    try:
        with pytest.raises(ValueError, match="ReplayingInput"):  # a plain input would lose the frames read ahead
            Pipeline.from_inputs(inp, TrackerConfig(particles=50), size_frames=8, live_size_frames=5)
        frames = ReplayingInput(inp)
        pipe = Pipeline.from_inputs(frames, TrackerConfig(particles=50), size_frames=8, live_size_frames=5)
        assert pipe.size_info["source"] == "estimated" and pipe.size_info["frames"] == "the first frames"
        assert near_rendered_top(pipe.model.dimensions.height)
        model = pipe.model
        steps = [(index, pipe.step(images, t, index)) for index, t, images in frames]
    finally:
        inp.close()
    assert [index for index, _ in steps] == list(range(8))
    assert pipe.model is model  # never rebuilt
    assert all(s.state is not None for _, s in steps)


def test_replaying_input_yields_what_it_read_ahead_then_the_rest():
    class Stream:
        """A live-like input: one pass, which a second iteration continues."""

        camera_names = ["a"]

        def __init__(self):
            self._frames = iter([(i, i / 10, {"a": None}) for i in range(5)])

        def __iter__(self):
            return self._frames

    frames = ReplayingInput(Stream())
    assert [f[0] for f in frames.read_ahead(3)] == [0, 1, 2]
    assert [f[0] for f in frames.read_ahead(2)] == [0, 1]  # what was read stays
    assert frames.camera_names == ["a"]
    assert [f[0] for f in frames] == [0, 1, 2, 3, 4]
    short = ReplayingInput(Stream())
    assert len(short.read_ahead(9)) == 5 and [f[0] for f in short] == [0, 1, 2, 3, 4]


def test_a_live_run_is_sized_before_its_first_frame_and_writes_every_frame(short_scene, tmp_path):
    """``track`` without reopen: every collector sees the estimated model from its open on, the BVH has one
    hierarchy (that model's) and every frame."""
    import json

    from ambicap.app import track
    from ambicap.io import BvhWriter

    class Sizes:
        def open(self, context):
            self.pipeline = context.pipeline
            self.seen = [context.pipeline.model.dimensions]

        def write(self, frame):
            self.seen.append(self.pipeline.model.dimensions)

        def close(self, summary):
            pass

    sizes = Sizes()
    inp, _ = open_for_tracking(scene=short_scene)
    try:
        summary = track(
            inp,
            tmp_path / "run",
            TrackerConfig(particles=50),
            no_video=True,
            progress=False,
            collect=[sizes],
            cues="paper",
        )
    finally:
        inp.close()
    out = tmp_path / "run"
    run = json.loads((out / "run.json").read_text())
    assert run["model"]["size"]["source"] == "estimated" and run["model"]["size"]["frames"] == "the first frames"
    assert summary.n_frames == run["frames_written"] == 8
    assert len(sizes.seen) == 9 and len(set(sizes.seen)) == 1 and sizes.seen[0] != DEFAULT_DIMENSIONS
    assert sizes.seen[0].as_dict() == run["model"]["dimensions"]
    text = (out / "ambicap.bvh").read_text()
    assert text.count("HIERARCHY") == 1 and "Frames: 8" in text
    assert len(text.split("Frame Time:")[1].strip().splitlines()[1:]) == 8
    ref = BvhWriter(tmp_path / "ref.bvh", BodyModel(sizes.seen[0]), 25.0)
    ref.close()
    assert text.split("MOTION")[0] == (tmp_path / "ref.bvh").read_text().split("MOTION")[0]
    rows = (out / "joints.csv").read_text().strip().splitlines()[1:]
    assert [int(r.split(",")[0]) for r in rows] == list(range(8))


@pytest.mark.bench
def test_eval_size_smoke(tmp_path, monkeypatch):
    from benchmarks import eval_size
    from benchmarks._common import set_smoke

    monkeypatch.setenv("AMBICAP_BENCH_RESULTS", str(tmp_path))
    try:
        results = eval_size.main(["--smoke", "--modes", "oracle"])
    finally:
        set_smoke(False)
    assert (tmp_path / "eval_size.json").exists()
    assert results["child"]["oracle"]["source"] == "estimated"


def test_floor_from_the_silhouettes_lowest_points():
    from ambicap.body.size import foot_bottom_height

    thin = [(-0.02, 0.02, -0.02, 0.02, 0.0, 1.45), HEAD]  # a pole under the head: its foot reads the floor
    for az in (0.0, 60.0, 150.0):
        cam = camera(az)
        assert foot_bottom_height(box_silhouette(cam, thin), cam, HEAD_CENTRE) == pytest.approx(0.0, abs=0.035)
        # a deeper body: its nearest sole is in front of the plane and reads low, by depth x tan(depression)
        z = foot_bottom_height(box_silhouette(cam, [BODY, HEAD]), cam, HEAD_CENTRE)
        assert -0.25 < z < -0.03
    rig = [camera(0.0, "a"), camera(90.0, "b")]
    sunk = SizeEstimator()
    for _ in range(5):
        shifted = [(x0, x1, y0, y1, z0 - 1.0, z1 - 1.0) for x0, x1, y0, y1, z0, z1 in thin]
        sunk.add([box_silhouette(c, shifted) for c in rig], rig, HEAD_CENTRE - (0, 0, 1.0))
    assert sunk.floor_estimate() == pytest.approx(-1.0, abs=0.03)
    assert SizeEstimator().floor_estimate() is None


def test_pipeline_reports_a_floor_far_from_z0(short_scene, caplog):
    from ambicap.pipeline import _size_of

    inp, reopen = open_for_tracking(scene=short_scene)
    try:
        pipe = Pipeline.from_inputs(inp, TrackerConfig(), reopen=reopen, size_frames=8)
    finally:
        inp.close()
    assert abs(pipe.size_info["floor_estimate_m"]) < 0.25  # the scene's floor is Z = 0 (the nearer toe reads low)
    est = SizeEstimator(tops=[1.5] * 5, head_heights=[1.4] * 5, bottoms=[-1.0] * 5)
    with caplog.at_level("INFO", logger="ambicap"):
        size = _size_of(est, None, "full", "test frames")
    floor = [r for r in caplog.records if "Z = -1.00 m" in r.getMessage()]
    assert len(floor) == 1 and floor[0].levelname == "INFO"  # an info line: the estimate is too coarse to warn
    assert size.info["floor_estimate_m"] == pytest.approx(-1.0)


def test_a_raised_forearm_taken_for_the_head_gives_no_top():
    cam = camera(30.0)
    forearm = (0.30, 0.35, -0.025, 0.025, 1.2, 1.75)  # 5 cm wide, raised in front of the body
    sil = box_silhouette(cam, [BODY, HEAD, forearm])
    assert head_top_height(sil, cam, np.array([0.325, 0.0, 1.62])) is None
    assert head_top_height(sil, cam, HEAD_CENTRE) == pytest.approx(1.70, abs=0.03)  # the true head still counts


def test_doubtful_estimates_are_told():
    from ambicap.body.size import SizeEstimate
    from ambicap.pipeline import size_doubt

    assert size_doubt(SizeEstimate(1.72, "silhouette top", 25, 0.01)) == ""
    assert "outside" in size_doubt(SizeEstimate(2.25, "silhouette top", 25, 0.01))
    assert "outside" in size_doubt(SizeEstimate(0.95, "silhouette top", 25, 0.01))
    assert "only 5 frames" in size_doubt(SizeEstimate(1.72, "silhouette top", 5, 0.01))
    assert "head centre" in size_doubt(SizeEstimate(1.72, "head centre", 25, 0.01))
