"""A dataset written by `clearbench dataset` reads back as NumPy arrays."""

import os
import subprocess

import numpy as np
import pytest

import clearbench


def test_a_dataset_reads_as_arrays(tmp_path):
    binary = os.environ.get("CLEARBENCH_BIN")
    if not binary:
        pytest.fail("CLEARBENCH_BIN (the clearbench binary) is not set: run through cargo test")
    out = tmp_path / "data"
    subprocess.run(
        [binary, "dataset", "--out", str(out), "--images", "2", "--split", "test"],
        check=True,
        capture_output=True,
    )
    data = clearbench.Dataset(str(out))
    assert len(data) == 2 and data.info["split"] == "test"
    image = data[1]
    assert image["rgb"].shape == (480, 640, 3) and image["rgb"].dtype == np.uint8
    assert image["depth_gt"].shape == (480, 640) and image["depth_gt"].dtype == np.float32
    assert image["normal"].shape == (480, 640, 3)
    ids = {o["id"] for o in image["objects"] if o["visible_pixels"] > 0}
    assert ids and ids <= set(np.unique(image["instance"]).tolist())
    assert np.allclose(image["world_from_camera"][3], [0, 0, 0, 1])
    # True depth is where something was hit; the raw sensor misses some of it on glass.
    assert (image["depth_gt"] > 0).mean() > 0.9
    np.testing.assert_array_equal(data[-1]["rgb"], image["rgb"])
    with pytest.raises(IndexError):
        data[2]
    with pytest.raises(ValueError):
        clearbench.Dataset(str(tmp_path / "missing"))
