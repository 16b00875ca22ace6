"""Shared fixtures of the people tests: the BlazePose models, loaded once, and
scikit-image's photographs."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from sarw_edge.people.blazepose import BlazePose


@pytest.fixture(scope="session")
def blazepose() -> BlazePose:
    return BlazePose()


@pytest.fixture(scope="session")
def astronaut() -> NDArray[np.uint8]:
    """skimage's astronaut.png (512 x 512 RGB): Eileen Collins, facing the camera, upper body."""
    from skimage import data

    out: NDArray[np.uint8] = data.astronaut()
    return out
