"""Steps per second from Python: one PickPlace step in ``state`` mode (the native call, and
through ``gymnasium.make`` with its wrappers), against ``cargo bench --bench env_step``'s
Rust figure; and ``gymnasium.make_vec`` with 1 and 2 environments.

    python python/benches/step.py [--steps N] [--repeats R]

Prints medians over ``R`` blocks of ``N`` steps each.
"""

import argparse
import statistics
import time

import gymnasium
import numpy as np

import clearbench

STILL = np.array([0, 0, 0, 0, 0, 0, -1.0])


def per_step(step, steps: int, repeats: int) -> float:
    """Median seconds per call of ``step`` over ``repeats`` blocks of ``steps`` calls."""
    blocks = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(steps):
            step()
        blocks.append((time.perf_counter() - start) / steps)
    return statistics.median(blocks)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    big = 10**9

    native = clearbench._native.Env("pick-place", max_steps=big)
    native.reset(seed=0)
    t_native = per_step(lambda: native.step(STILL), args.steps, args.repeats)
    print(f"native Env.step (state): {t_native * 1e6:.0f} µs")

    env = gymnasium.make("clearbench/PickPlace-v0", max_steps=big)
    env.reset(seed=0)
    t_gym = per_step(lambda: env.step(STILL), args.steps, args.repeats)
    print(f"gymnasium.make(...).step (state): {t_gym * 1e6:.0f} µs")

    rates = {}
    for n in (1, 2):
        envs = gymnasium.make_vec("clearbench/PickPlace-v0", num_envs=n, max_steps=big)
        envs.reset(seed=0)
        actions = np.tile(STILL, (n, 1))
        t = per_step(lambda: envs.step(actions), args.steps, args.repeats)
        rates[n] = n / t
        print(f"make_vec num_envs={n}: {rates[n]:.0f} env steps/s ({t * 1e6:.0f} µs per vector step)")
    print(f"make_vec speed-up with 2 environments: {rates[2] / rates[1]:.2f}x")


if __name__ == "__main__":
    main()
