"""clearbench from Python: the benchmark's tasks as Gymnasium environments, the benchmark with
your own estimator in the perception slot, and the datasets as NumPy arrays.

    import gymnasium, clearbench
    env = gymnasium.make("clearbench/PickPlace-v0", obs_mode="rgbd")
    obs, info = env.reset(seed=0)

The heavy work runs in Rust with the GIL released.
"""

from __future__ import annotations

import json
import warnings
from typing import Any, Callable, Iterable, Sequence, Union

from . import _native
from ._native import CATEGORY_NAMES, Dataset, oracle_detections
from .envs import ClearbenchEnv, ClearbenchVecEnv, register_envs

__all__ = [
    "CATEGORY_NAMES",
    "ClearbenchEnv",
    "ClearbenchVecEnv",
    "Dataset",
    "bench",
    "oracle_detections",
]

Estimator = Union[str, Callable[[dict], Iterable[dict]]]


def bench(
    task: str,
    estimator: Estimator = "oracle",
    episodes: int = 20,
    seed: int = 0,
    jobs: int = 1,
    out: str = "out/bench-python",
    split: str = "test",
    objects: Sequence[str] | None = None,
    masks: str = "predicted",
    budget_secs: float = 60.0,
    calibration_error: tuple[float, float] = (3.0, 0.3),
    name: str | None = None,
) -> dict[str, Any]:
    """Runs the benchmark ``task`` (``"pick-place"`` or ``"pour"``) and returns its
    ``results.json`` (also written to ``out``), as ``clearbench bench`` does.

    ``estimator`` is a built-in pose source (``"oracle"``, ``"transnet"``, ``"baseline"``) or
    a callable ``estimator(obs) -> list[dict]``. ``obs`` holds ``rgb`` ``[h, w, 3]`` uint8,
    ``depth`` ``[h, w]`` float32 (the raw sensor depth, m, 0 where none), ``intrinsics``
    ``[3, 3]``, ``world_from_camera`` ``[4, 4]`` (as the robot believes it) and ``time``.
    Each detection is a dict with ``category`` (a name of ``CATEGORY_NAMES`` or its index),
    ``size`` (the box, m), the pose as ``position`` and ``quaternion`` ``[x, y, z, w]``
    (``world_from_object``) or as a ``world_from_object`` or ``camera_from_object`` 4×4
    matrix, and optionally ``score`` (default 1) and ``mask`` ``[h, w]`` bool (default: the
    image of the box). The task's target is the detection whose mask overlaps the object's
    most (IoU ≥ 0.5).

    An estimator that raises or returns malformed detections fails that episode, with the
    reason recorded and warned about; the run goes on. ``calibration_error`` is (mm, deg).
    """
    text = _native.bench(
        task,
        estimator,
        episodes=episodes,
        seed=seed,
        jobs=jobs,
        out=str(out),
        split=split,
        objects=None if objects is None else list(objects),
        masks=masks,
        budget_secs=budget_secs,
        calibration_error=calibration_error,
        name=name,
    )
    results = json.loads(text)
    for episode in results.get("episodes", []):
        failure = episode.get("failure") or ""
        if failure.startswith("error:"):
            warnings.warn(
                f"episode {episode['index']}: {failure}", RuntimeWarning, stacklevel=2
            )
    return results


register_envs()
