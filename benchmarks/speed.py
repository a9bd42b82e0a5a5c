"""Speed of the acteach engine on this machine, with stable-baselines3's A2C beside it when it is installed.

Prints, for each of the eight experiments, the environment steps per second of its five seeds (trained side by
side in one worker), the wall time of the full reproduction (8 experiments x 5 seeds, full specs, empty
cache, every core), online actor-critic at the OSPL-A spec with 5 seeds on every core, and SB3 A2C doing the
same kind of work as its users would: one process per core, one env each, a [32, 32] network, n_steps 8.

    python benchmarks/speed.py [--sb3-steps 20000] [--skip-full]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

SB3_SCRIPT = """
import sys, time, warnings
import torch
torch.set_num_threads(1)
from stable_baselines3 import A2C
warnings.filterwarnings("ignore")  # after the imports, which set filters of their own
seed, steps = int(sys.argv[1]), int(sys.argv[2])
model = A2C("MlpPolicy", "CartPole-v0", n_steps=8, policy_kwargs=dict(net_arch=[32, 32]), seed=seed, device="cpu")
model.learn(steps)
"""


def timed_run(specs, seeds, workers):
    """Train on an empty cache; returns (wall seconds, results by tag)."""
    from acteach.runner import run_many

    with tempfile.TemporaryDirectory() as cache:
        os.environ["ACTEACH_CACHE"] = cache
        start = time.perf_counter()
        results = run_many(specs, seeds, workers=workers, progress=False)
        return time.perf_counter() - start, results


def steps_of(experiment) -> int:
    return sum(run.env_steps[-1] for run in experiment.runs if run.env_steps)


def sb3_run(args: tuple[int, int]) -> float:
    seed, steps = args
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", SB3_SCRIPT, str(seed), str(steps)], check=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sb3-steps", type=int, default=20_000, help="environment steps per SB3 seed")
    parser.add_argument("--skip-full", action="store_true", help="skip the full reproduction")
    args = parser.parse_args()

    import torch

    from acteach.specs import SPECS, get_spec

    cores = os.cpu_count() or 1
    seeds = range(5)
    print(f"machine: {cores} cores, torch {torch.__version__}, CPU capability {torch.backends.cpu.get_cpu_capability()}")

    if not args.skip_full:
        wall, results = timed_run(list(SPECS.values()), seeds, workers=cores)
        print(f"\nfull reproduction (8 experiments x 5 seeds, empty cache, {cores} workers): {wall:.1f} s wall")
        print(f"{'experiment':<14}{'env steps':>11}{'worker s':>10}{'steps/s':>10}")
        for tag, experiment in results.items():
            seconds = max(run.wall_seconds for run in experiment.runs)
            print(f"{tag:<14}{steps_of(experiment):>11}{seconds:>10.1f}{steps_of(experiment) / seconds:>10.0f}")

    wall, results = timed_run([get_spec("OSPL-A")], seeds, workers=cores)
    ours = steps_of(results["OSPL-A"]) / wall
    print(f"\nonline actor-critic, OSPL-A, 5 seeds on {cores} cores: {steps_of(results['OSPL-A'])} env steps "
          f"in {wall:.1f} s = {ours:.0f} env steps/s")

    try:
        import stable_baselines3
    except ImportError:
        print("stable-baselines3 is not installed (pip install -e '.[sb3]'): no comparison")
        return
    start = time.perf_counter()
    with ProcessPoolExecutor(cores) as pool:
        list(pool.map(sb3_run, [(seed, args.sb3_steps) for seed in seeds]))
    wall = time.perf_counter() - start
    theirs = 5 * args.sb3_steps / wall
    print(f"SB3 {stable_baselines3.__version__} A2C, 5 seeds x {args.sb3_steps} steps, one process per core, "
          f"one env, [32, 32], n_steps 8: {wall:.1f} s = {theirs:.0f} env steps/s")
    print(f"acteach / SB3: {ours / theirs:.1f}x")


if __name__ == "__main__":
    main()
