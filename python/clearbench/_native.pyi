"""Type stubs of the extension module (the Rust side of the package)."""

from os import PathLike
from typing import Any, Callable, Iterable, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt
from typing_extensions import TypedDict, Unpack

CATEGORY_NAMES: list[str]
CONTROL_RATE_HZ: float

Observation = dict[str, npt.NDArray[Any]]
Info = dict[str, Any]

class EnvKeywords(TypedDict, total=False):
    """The environments' keywords (defaults in brackets)."""

    obs_mode: str  # state | rgbd | pointcloud [state]
    control_mode: str  # pd_ee_delta_pose | pd_joint_pos [pd_ee_delta_pose]
    image_scale: float  # of the 640x480 image [1.0]
    control_hz: float  # steps per simulated second, a divisor of 120 [20]
    max_steps: int  # steps before truncation [400]
    points: int  # points of a pointcloud observation [4096]
    split: str  # train | test | novel [test]
    episodes: int  # episodes per category in the benchmark list [20]
    categories: Optional[Sequence[str]]  # [water_cup, wine_cup]

class Env:
    def __init__(self, task: str, **kwargs: Unpack[EnvKeywords]) -> None: ...
    def reset(
        self, seed: Optional[int] = None, episode: Optional[int] = None
    ) -> tuple[Observation, Info]: ...
    def step(
        self, action: npt.NDArray[np.float64]
    ) -> tuple[Observation, float, bool, bool, Info]: ...
    @property
    def action_len(self) -> int: ...
    @property
    def image_shape(self) -> tuple[int, int]: ...
    @property
    def arm_limits(self) -> list[tuple[float, float]]: ...
    @property
    def list_len(self) -> int: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def control_hz(self) -> float: ...

class VecEnv:
    def __init__(self, num_envs: int, task: str, **kwargs: Unpack[EnvKeywords]) -> None: ...
    def reset(
        self, seeds: Optional[Sequence[Optional[int]]] = None
    ) -> tuple[Observation, list[Info]]: ...
    def step(
        self, actions: npt.NDArray[np.float64]
    ) -> tuple[Observation, list[float], list[bool], list[bool], list[Info]]: ...
    @property
    def num_envs(self) -> int: ...

class Dataset:
    def __init__(self, dir: Union[str, PathLike[str]]) -> None: ...
    def __len__(self) -> int: ...
    def __getitem__(self, index: int) -> dict[str, Any]: ...
    @property
    def info(self) -> dict[str, Any]: ...

def bench(
    task: str,
    estimator: Union[str, Callable[[Observation], Iterable[dict[str, Any]]]],
    episodes: int = 20,
    seed: int = 0,
    jobs: int = 1,
    out: Union[str, PathLike[str]] = "out/bench-python",
    split: str = "test",
    objects: Optional[Sequence[str]] = None,
    masks: str = "predicted",
    budget_secs: float = 60.0,
    calibration_error: tuple[float, float] = (3.0, 0.3),
    name: Optional[str] = None,
) -> str: ...
def oracle_detections() -> list[dict[str, Any]]: ...
