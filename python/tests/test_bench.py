"""Bring your own estimator: a Python callable in the perception slot follows the protocol
of the built-in sources, and its failures fail only their episodes."""

import json

import pytest

import clearbench

WALL = {"wall_secs", "wall_ms", "profile"}


def strip(value):
    """The results without wall times and without the source's name."""
    if isinstance(value, dict):
        return {
            k: strip(v)
            for k, v in value.items()
            if k not in WALL and k not in {"pose_source", "estimator"}
        }
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def test_a_callable_returning_the_oracles_detections_gives_the_oracles_results(tmp_path):
    common = dict(episodes=2, seed=4, objects=["water_cup", "wine_cup"])
    oracle = clearbench.bench("pick-place", "oracle", out=tmp_path / "oracle", **common)

    def my_oracle(obs):
        assert obs["rgb"].shape == (480, 640, 3) and obs["depth"].dtype.name == "float32"
        return clearbench.oracle_detections()

    mine = clearbench.bench("pick-place", my_oracle, out=tmp_path / "mine", **common)
    assert mine["pose_source"] == {"kind": "external"}
    assert mine["estimator"] == "my_oracle"
    assert strip(mine) == strip(oracle)
    on_disk = json.loads((tmp_path / "mine" / "results.json").read_text())
    assert strip(on_disk) == strip(oracle)
    assert sum(e["pick_success"] for e in oracle["episodes"]) >= 3


def test_an_estimator_that_raises_or_lies_fails_its_episodes_only(tmp_path):
    def raises(obs):
        raise KeyError("no cup here")

    def no_size(obs):
        return [{"category": "water_cup", "position": [0.7, 0, 0.8], "quaternion": [0, 0, 0, 1]}]

    def finds_nothing(obs):
        return []

    for estimator, reason in [
        (raises, "KeyError"),
        (no_size, "size"),
        (finds_nothing, "no detection"),
    ]:
        with pytest.warns(RuntimeWarning) if reason != "no detection" else _nothing():
            results = clearbench.bench(
                "pick-place", estimator, episodes=1, objects=["water_cup"], out=tmp_path / reason
            )
        [episode] = results["episodes"]
        assert not episode["pick_success"]
        assert reason in episode["failure"], episode["failure"]


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="estimator"):
        clearbench.bench("pick-place", "telepathy", episodes=1)
    with pytest.raises(ValueError, match="task"):
        clearbench.bench("juggle", "oracle", episodes=1)
    with pytest.raises(RuntimeError, match="only available inside"):
        clearbench.oracle_detections()


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False
