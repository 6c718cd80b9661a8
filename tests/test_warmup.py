"""Kernels compiled before the first tracked frame, once per installation (ambicap.app.warmup)."""

from __future__ import annotations

import logging

from ambicap.app import track, warmup


def test_warm_up_runs_once_and_leaves_its_marker(tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("AMBICAP_CACHE_DIR", str(tmp_path))
    marker = warmup.warm_marker()
    assert marker is not None and marker.parent == tmp_path and not marker.exists()
    with caplog.at_level(logging.INFO, logger="ambicap"):
        seconds = warmup.ensure_compiled(track)
    assert seconds is not None and seconds > 0  # it tracked its scene (both cue paths) without failing
    assert marker.exists()
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING], caplog.text
    assert warmup.ensure_compiled(track) is None  # the second time: nothing to do
    assert warmup.warm_marker() == marker  # same sources, same key


def test_no_cache_folder_means_no_warm_up(monkeypatch):
    monkeypatch.setenv("AMBICAP_CACHE_DIR", "")
    assert warmup.warm_marker() is None
    assert warmup.ensure_compiled(track) is None


def test_the_marker_follows_the_kernel_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("AMBICAP_CACHE_DIR", str(tmp_path))
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    kernel = pkg / "k.py"
    kernel.write_text("import numba\n")
    (pkg / "plain.py").write_text("x = 1\n")
    monkeypatch.setattr(warmup, "_PACKAGE", pkg)
    assert warmup._kernel_modules() == [kernel]
    before = warmup.warm_marker()
    kernel.write_text("import numba\n\n# edited\n")
    assert warmup.warm_marker() != before  # an edited kernel module warms up again
