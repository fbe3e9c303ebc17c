"""Shared fixtures: small images keep the image modes quick."""

import pytest

IMAGE_SCALE = 0.25


@pytest.fixture
def small():
    """Keywords for quick environments: quarter-size images, few points, short episodes."""
    return {"image_scale": IMAGE_SCALE, "points": 256, "max_steps": 60}
