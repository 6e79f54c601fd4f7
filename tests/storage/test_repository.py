"""Writing and reading episodes: one transaction per episode, validation at the boundary."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import numpy as np
import pytest
from episode_factory import make_episode
from pydantic import ValidationError
from sqlalchemy.exc import IntegrityError

from gaitwatch.storage import repository
from gaitwatch.storage.db import Database
from gaitwatch.storage.models import GAIT_KEYS
from gaitwatch.storage.schemas import EpisodeCreate

T0 = datetime(2026, 12, 1, 8, 30, tzinfo=UTC)


def test_round_trip_of_an_episode_with_steps_and_strides(db: Database) -> None:
    rng = np.random.default_rng(2)
    created = make_episode(rng, T0, speed_mps=0.93, n_steps=9)
    with db.session(write=True) as session:
        episode_id = repository.record_episode(session=session, episode=created)
    with db.session() as session:
        episode = repository.get_episode(session=session, episode_id=episode_id)
        assert episode is not None
        assert episode.camera.name == "hallway"
        assert episode.start_utc == T0 and episode.start_utc.tzinfo is UTC
        assert episode.end_utc == created.end
        gait = episode.gait()
        assert list(gait) == list(GAIT_KEYS)
        assert gait == pytest.approx(created.gait)
        assert gait["steps"] == 9 and gait["quality"] == 0.8
        assert [s.seq for s in episode.step_rows] == list(range(9))
        assert [s.side for s in episode.step_rows][:3] == ["L", "R", "L"]
        assert [s.length_m for s in episode.step_rows] == pytest.approx(
            [s["length_m"] for s in created.steps]
        )
        assert len(episode.stride_rows) == 7
        assert {s.bout for s in episode.step_rows} == {0}
        assert episode.stride_rows[0].knee_rom_deg == pytest.approx(
            created.strides[0]["knee_rom_deg"]
        )


def test_numpy_values_nan_and_quality_in_gait(db: Database) -> None:
    created = EpisodeCreate(
        camera="kitchen",
        start=datetime(2026, 12, 1, 9, 0, tzinfo=UTC),
        end=datetime(2026, 12, 1, 10, 0, 5, tzinfo=UTC),
        status="measured",
        gait={"speed_mps": np.float32(1.25), "steps": np.int64(6), "stride_time_cv_pct": np.nan,
              "quality": 0.6},
        steps=[{"length_m": np.float64(0.6), "side": "R"}],
    )  # fmt: skip
    assert created.quality == 0.6
    with db.session(write=True) as session:
        episode_id = repository.record_episode(session=session, episode=created)
    with db.session() as session:
        episode = repository.get_episode(session=session, episode_id=episode_id)
        assert episode is not None
        assert episode.speed_mps == pytest.approx(1.25)
        assert episode.steps == 6 and isinstance(episode.steps, int)
        assert episode.stride_time_cv_pct is None and episode.cadence_spm is None
        assert episode.quality == 0.6
        assert episode.step_rows[0].length_m == 0.6 and episode.step_rows[0].seq == 0


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"gait": {"speed": 1.0}}, "unknown keys \\['speed'\\]"),
        ({"start": datetime(2026, 12, 1, 9, 0)}, "timezone"),
        ({"end": datetime(2026, 12, 1, 8, 0, tzinfo=UTC)}, "before it starts"),
        ({"status": "failed"}, "needs a reason"),
        ({"status": "lost", "reason": "x"}, "status"),
        ({"steps": [{"length": 0.5}]}, "steps\\[0\\] has unknown keys"),
        ({"steps": [{"side": "left"}]}, "side must be"),
        ({"gait": {"speed_mps": float("inf")}}, "infinite"),
        ({"gait": {"steps": 6.5}}, "whole number"),
        ({"quality": 1.5}, "less than or equal to 1"),
        ({"camera": ""}, "at least 1 character"),
    ],
)
def test_bad_episodes_are_refused_with_a_message(change: dict, message: str) -> None:
    fields = {
        "camera": "hallway",
        "start": datetime(2026, 12, 1, 9, 0, tzinfo=UTC),
        "end": datetime(2026, 12, 1, 9, 0, 10, tzinfo=UTC),
        "status": "measured",
        **change,
    }
    with pytest.raises(ValidationError, match=message):
        EpisodeCreate(**fields)


def test_a_failing_write_leaves_nothing_of_the_episode(db: Database) -> None:
    rng = np.random.default_rng(3)
    good = make_episode(rng, T0, camera="porch")
    # Bypass validation so that the database's own CHECK refuses the last step.
    bad_steps = [*good.steps[:-1], {**good.steps[-1], "side": "X"}]
    bad = EpisodeCreate.model_construct(**{**dict(good), "steps": bad_steps})
    with pytest.raises(IntegrityError, match="CHECK constraint failed"):
        with db.session(write=True) as session:
            repository.record_episode(session=session, episode=bad)
    with db.session() as session:
        counts = repository.count_rows(session=session)
    assert counts["episodes"] == 0 and counts["steps"] == 0 and counts["strides"] == 0
    assert counts["cameras"] == 0  # the camera row was part of the same transaction


def test_list_episodes_newest_first_with_keyset_pages(db: Database) -> None:
    rng = np.random.default_rng(4)
    with db.session(write=True) as session:
        ids = [
            repository.record_episode(
                session=session, episode=make_episode(rng, T0 + timedelta(minutes=i // 2))
            )
            for i in range(11)  # pairs share a start: the id breaks the tie
        ]
    with db.session() as session:
        seen, after = [], None
        while True:
            page = repository.list_episodes(session=session, limit=4, after=after)
            if not page:
                break
            seen += [e.id for e in page]
            after = (page[-1].start_utc, page[-1].id)
        assert seen == sorted(ids, key=lambda i: ((i - 1) // 2, i), reverse=True)
        window = repository.list_episodes(
            session=session, since=T0 + timedelta(minutes=1), until=T0 + timedelta(minutes=3)
        )
        assert sorted(e.id for e in window) == ids[2:6]


def test_update_replaces_a_processing_row_and_its_rows_in_place(db: Database) -> None:
    rng = np.random.default_rng(5)
    measured = make_episode(rng, T0, n_steps=6)
    queued = EpisodeCreate(
        camera="hallway", start=T0, end=measured.end, status="processing",
        reason="queued for measurement", gait={"duration_s": 5.0},
    )  # fmt: skip
    with db.session(write=True) as session:
        row = repository.record_episode(session=session, episode=queued)
    with db.session(write=True) as session:
        assert repository.update_episode(session=session, episode_id=row, episode=measured) == row
    with db.session() as session:
        episode = repository.get_episode(session=session, episode_id=row)
        assert episode is not None and (episode.status, episode.reason) == ("measured", None)
        assert len(episode.step_rows) == 6 and episode.gait() == pytest.approx(measured.gait)
        assert repository.count_rows(session=session)["episodes"] == 1
    # a row that is not this episode's any more (a new database file): recorded anew
    other = make_episode(rng, T0 + timedelta(hours=1), status="failed")
    with db.session(write=True) as session:
        again = repository.update_episode(session=session, episode_id=row, episode=other)
    assert again != row
    with db.session() as session:
        assert repository.count_rows(session=session)["episodes"] == 2
        first = repository.get_episode(session=session, episode_id=row)
        assert first is not None and first.status == "measured"


def test_interrupt_processing_marks_only_processing_rows(db: Database) -> None:
    rng = np.random.default_rng(6)
    for i, status in enumerate(("processing", "measured", "processing", "unmeasurable")):
        with db.session(write=True) as session:
            repository.record_episode(
                session=session,
                episode=make_episode(rng, T0 + timedelta(minutes=i), status=status),
            )
    with db.session(write=True) as session:
        assert repository.interrupt_processing(session=session, reason="stopped") == 2
    with db.session() as session:
        rows = repository.list_episodes(session=session)
        assert sorted(e.status for e in rows) == [
            "interrupted", "interrupted", "measured", "unmeasurable"
        ]  # fmt: skip
        assert {e.reason for e in rows if e.status == "interrupted"} == {"stopped"}
