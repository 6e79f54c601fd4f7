"""Names of the 19 model points and their bones: the vocabulary shared by the whole project.

Every trajectory exchanged between modules is a mapping ``name -> (T, 3)``
array of world coordinates in metres (z up, floor z = 0), with NaN rows for
frames where the point is unknown. ``l_``/``r_`` is the person's own side.
"""

from __future__ import annotations

JOINTS: tuple[str, ...] = (
    "sacrum",  # 0: root of the kinematic tree, mid-point between the hip joint centres
    "neck",  # 1: base of the neck (C7 level), origin of the arm chains
    "head",  # 2: head centre
    "l_shoulder",
    "r_shoulder",
    "l_elbow",
    "r_elbow",
    "l_wrist",
    "r_wrist",
    "l_hip",  # 9: hip joint centres (not skin points)
    "r_hip",
    "l_knee",
    "r_knee",
    "l_ankle",
    "r_ankle",
    "l_heel",
    "r_heel",
    "l_toe",
    "r_toe",
)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINTS)}

# Parent of each point in the kinematic tree (-1 for the root). Four chains
# leave the trunk: two legs from the sacrum, two arms from the neck.
PARENT: tuple[int, ...] = (-1, 0, 1, 1, 1, 3, 4, 5, 6, 0, 0, 9, 10, 11, 12, 13, 14, 13, 14)

LOWER_BODY: tuple[str, ...] = ("l_hip", "r_hip", "l_knee", "r_knee", "l_ankle", "r_ankle")


def mirror_name(name: str) -> str:
    """The same point on the other side ('l_knee' <-> 'r_knee'); central points are their own."""
    if name.startswith("l_"):
        return "r_" + name[2:]
    if name.startswith("r_"):
        return "l_" + name[2:]
    return name
