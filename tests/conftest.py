"""Suite-wide fixtures: where the shared test data lies, and rendered scenes."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:  # so that `tests.utils` imports however pytest is started
    sys.path.insert(0, str(REPO_ROOT))

SHARED_DATA = REPO_ROOT.parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the checkout; the test is skipped when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"needs the shared test data in {SHARED_DATA} (../shared/data beside the repo)")
    return SHARED_DATA


@pytest.fixture(scope="session")
def normative_side_scene():
    """(ScenePaths, truth) of the normative walk across the side view, 6 s at 20 fps (cached)."""
    from tests.utils.scenes import normative_scene

    return normative_scene("side")


@pytest.fixture(scope="session")
def normative_two_view_scene():
    """(ScenePaths, truth) of the normative walk seen by two cameras 90 degrees apart (cached)."""
    from tests.utils.scenes import normative_scene

    return normative_scene("two")
