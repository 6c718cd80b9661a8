"""The cue accuracy benchmark (benchmarks/eval_cues.py) runs in its smoke mode, and its hand scoring is right."""

import numpy as np
import pytest

from ambicap.cues import Hypothesis
from benchmarks import eval_cues
from benchmarks._common import set_smoke


def test_score_hands_labels_and_false_hands():
    tl, tr = np.array([0.3, 0.0, 1.0]), np.array([-0.3, 0.0, 1.0])
    right = eval_cues.score_hands(Hypothesis(None, tl + 0.01, tr, 0.0), tl, tr)
    assert right["found"] == {"l": True, "r": True} and right["exchanged"] is False and right["false"] == 0
    swapped = eval_cues.score_hands(Hypothesis(None, tr, tl, 0.0), tl, tr)
    assert swapped["exchanged"] is True
    far = eval_cues.score_hands(Hypothesis(None, tl + [0, 0, 0.5], None, 0.0), tl, tr)
    assert far["false"] == 1 and far["exchanged"] is None and far["found"] == {"l": False, "r": False}
    assert eval_cues.score_hands(None, tl, tr)["errors"] == []


@pytest.mark.bench
def test_eval_cues_smoke(tmp_path, monkeypatch):
    monkeypatch.setenv("AMBICAP_BENCH_RESULTS", str(tmp_path / "results"))
    try:
        res = eval_cues.main(["--smoke", "--scene-dir", str(tmp_path / "scenes")])
    finally:
        set_smoke(False)
    assert res["walk"]["frames"] == 4
    assert (tmp_path / "results" / "eval_cues.json").exists()
