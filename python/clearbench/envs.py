"""Gymnasium environments of the benchmark's tasks (``clearbench/PickPlace-v0``,
``clearbench/Pour-v0``, ``clearbench/Lift-v0``), one at a time or vectorised in Rust threads.

``reset(seed=S, options={"episode": K})`` starts episode ``K`` (default 0) of the benchmark
list of seed ``S``: the scene of ``clearbench bench --seed S``'s episode ``K``. ``reset()``
without a seed goes on to the list's next episode. The robot starts in the ready pose,
after the scene has settled as in the benchmark.

Observation modes (``obs_mode``): ``state`` (proprioception, the object's and goal's true
poses: privileged), ``rgbd`` (proprioception, the head camera's colour, raw ``l515`` depth in
metres, intrinsics and ``world_from_camera`` as the robot believes it) and ``pointcloud``
(proprioception, ``points`` points of the raw depth in the world frame with colours).

Control modes (``control_mode``): ``pd_ee_delta_pose`` (``[dx, dy, dz, droll, dpitch, dyaw,
gripper]`` in [-1, 1], up to 2 cm and 0.1 rad a step, through the QP IK) and ``pd_joint_pos``
(the 8 arm joints' targets, torso first, then the gripper). The gripper closes for a last
value ≥ 0 and opens below. Steps are 1/20 s (``control_hz``).

Rewards are dense (reaching, grasping, the task's progress; 5 on success); ``terminated`` is
the benchmark's success check, judged on the simulator's truth.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native

TASKS = {"PickPlace": "pick-place", "Pour": "pour", "Lift": "lift"}

_INF = np.float32(np.inf)


def _box(shape: tuple[int, ...], low: float = -np.inf, high: float = np.inf) -> spaces.Box:
    return spaces.Box(low=np.float32(low), high=np.float32(high), shape=shape, dtype=np.float32)


def _spaces(native: Any, obs_mode: str, control_mode: str, points: int):
    observation = {
        "qpos": _box((10,)),
        "qvel": _box((10,)),
        "ee_pose": _box((7,)),
    }
    if obs_mode == "state":
        observation["object_pose"] = _box((7,))
        observation["goal"] = _box((3,))
    elif obs_mode == "rgbd":
        h, w = native.image_shape
        observation["rgb"] = spaces.Box(0, 255, (h, w, 3), np.uint8)
        observation["depth"] = _box((h, w), 0.0)
        observation["intrinsics"] = _box((3, 3))
        observation["world_from_camera"] = _box((4, 4))
    elif obs_mode == "pointcloud":
        observation["xyz"] = _box((points, 3))
        observation["rgb"] = spaces.Box(0, 255, (points, 3), np.uint8)
    if control_mode == "pd_joint_pos":
        limits = np.asarray(native.arm_limits, dtype=np.float64)
        low = np.append(np.clip(limits[:, 0], -np.pi, np.pi), -1.0).astype(np.float32)
        high = np.append(np.clip(limits[:, 1], -np.pi, np.pi), 1.0).astype(np.float32)
        action = spaces.Box(low, high, dtype=np.float32)
    else:
        action = _box((native.action_len,), -1.0, 1.0)
    return spaces.Dict(observation), action


def _action(action: Any, length: int, rows: int | None = None) -> np.ndarray:
    array = np.asarray(action, dtype=np.float64)
    shape = (length,) if rows is None else (rows, length)
    if array.shape != shape:
        raise ValueError(f"action of shape {array.shape}: expected {shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError("action holds NaN or infinite values")
    return np.ascontiguousarray(array)


class ClearbenchEnv(gymnasium.Env):
    """One environment of a clearbench task (see the module's docs)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        task: str = "pick-place",
        obs_mode: str = "state",
        control_mode: str = "pd_ee_delta_pose",
        image_scale: float = 1.0,
        control_hz: float = 20.0,
        max_steps: int = 400,
        points: int = 4096,
        split: str = "test",
        episodes: int = 20,
        categories: list[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r}: use obs_mode='rgbd' for images")
        self._native = _native.Env(
            task,
            obs_mode=obs_mode,
            control_mode=control_mode,
            image_scale=image_scale,
            control_hz=control_hz,
            max_steps=max_steps,
            points=points,
            split=split,
            episodes=episodes,
            categories=categories,
        )
        self.observation_space, self.action_space = _spaces(
            self._native, obs_mode, control_mode, points
        )
        self.obs_mode, self.control_mode = obs_mode, control_mode
        self.render_mode = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        episode = (options or {}).get("episode")
        return self._native.reset(seed=seed, episode=episode)

    def step(self, action: Any):
        return self._native.step(_action(action, self.action_space.shape[0]))


def _infos(infos: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-environment info dicts as Gymnasium's vector infos: arrays with ``_key`` masks."""
    out: dict[str, Any] = {}
    for key in infos[0]:
        out[key] = np.array([info[key] for info in infos])
        out["_" + key] = np.ones(len(infos), dtype=bool)
    return out


class ClearbenchVecEnv(VectorEnv):
    """``num_envs`` environments of one task stepped in parallel Rust threads, with
    next-step autoreset: the step after an episode ends resets it and ignores its action."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 2, task: str = "pick-place", **kwargs: Any) -> None:
        kwargs.pop("render_mode", None)
        obs_mode = kwargs.get("obs_mode", "state")
        control_mode = kwargs.get("control_mode", "pd_ee_delta_pose")
        points = kwargs.get("points", 4096)
        self._native = _native.VecEnv(num_envs, task, **kwargs)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _spaces(
            _native.Env(task, **kwargs), obs_mode, control_mode, points
        )
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = None

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        if isinstance(seed, int):
            seeds = [seed + k for k in range(self.num_envs)]
        elif seed is None:
            seeds = [None] * self.num_envs
        else:
            seeds = list(seed)
        self._np_random_seed = seeds[0] if seeds and seeds[0] is not None else None
        obs, infos = self._native.reset(seeds)
        return obs, _infos(infos)

    def step(self, actions: Any):
        array = _action(actions, self.single_action_space.shape[0], rows=self.num_envs)
        obs, rewards, terminated, truncated, infos = self._native.step(array)
        return (
            obs,
            np.asarray(rewards, dtype=np.float64),
            np.asarray(terminated, dtype=bool),
            np.asarray(truncated, dtype=bool),
            _infos(infos),
        )


def register_envs() -> None:
    """Registers ``clearbench/PickPlace-v0``, ``clearbench/Pour-v0`` and ``clearbench/Lift-v0``."""
    for name, task in TASKS.items():
        env_id = f"clearbench/{name}-v0"
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point="clearbench.envs:ClearbenchEnv",
            vector_entry_point="clearbench.envs:ClearbenchVecEnv",
            kwargs={"task": task},
            disable_env_checker=False,
        )
