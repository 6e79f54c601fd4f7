"""Silhouettes kept at one bit a pixel while they wait: a 640x480 mask takes 38 kB, not 307 kB.

The episode buffer of the daemon and the frames `hindsight` holds back both
keep masks this way; they stay in memory, like every other image here.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


def pack_mask(mask: NDArray[np.bool_]) -> NDArray[np.uint8]:
    """The mask's pixels, row by row, 8 to a byte."""
    return np.packbits(np.asarray(mask, dtype=bool).reshape(-1))


def unpack_mask(bits: NDArray[np.uint8], height: int, width: int) -> NDArray[np.bool_]:
    """The (height, width) bool mask `pack_mask` packed."""
    return np.unpackbits(bits, count=height * width).reshape(height, width).astype(bool)
