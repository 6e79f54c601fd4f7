"""Reading frames from a video file in memory, with steps and limits, and the source errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from charuco_scene import WAVE_BOARD, waving_frames, write_video

from gaitwatch.daemon.calibrate.board import BoardDetector
from gaitwatch.daemon.calibrate.frames import FrameSource, SourceError, auto_step
from gaitwatch.daemon.calibrate.intrinsics import collect_views


def numbered_video(path: Path, n: int = 10, fps: float = 20.0) -> None:
    frames = [np.full((48, 64), 20 * i, np.uint8) for i in range(n)]
    write_video(str(path), frames, fps=fps)


def test_steps_and_limits(tmp_path: Path) -> None:
    video = tmp_path / "n.avi"
    numbered_video(video)
    with FrameSource(str(video)) as src:
        assert not src.info.live and src.info.size == (64, 48) and src.info.frame_count == 10
        assert src.info.fps == pytest.approx(20.0)
        got = [(i, int(f[0, 0, 0])) for i, f in src.frames(step=3)]
    assert got == [(0, 0), (3, 60), (6, 120), (9, 180)]
    with FrameSource(str(video)) as src:
        assert [i for i, _ in src.frames(max_frames=2)] == [0, 1]
    with FrameSource(str(video)) as src:
        assert auto_step(src.info, 5.0) == 4


def test_missing_folder_and_unreadable_sources(tmp_path: Path) -> None:
    with pytest.raises(SourceError, match="no such video file"):
        FrameSource(str(tmp_path / "missing.mp4"))
    with pytest.raises(SourceError, match="is a folder"):
        FrameSource(str(tmp_path))
    bad = tmp_path / "bad.avi"
    bad.write_bytes(b"\x00" * 1000)
    with pytest.raises(SourceError, match="cannot open"):
        FrameSource(str(bad))


def test_live_style_progress_and_early_stop() -> None:
    det = BoardDetector(WAVE_BOARD)
    frames = waving_frames()
    seen: list[tuple[int, int, int]] = []
    # the 15 views twice over: after 20 views 15 distinct ones are known, so stop at 12
    source = enumerate(frames + frames)
    views, _, n = collect_views(
        source, det, progress=lambda *a: seen.append(a), stop_at_distinct=12
    )
    assert seen == [(10, 10, 10)] + [(20, 20, seen[1][2])] and seen[1][2] >= 12
    assert len(views) == 20 and n == 20
