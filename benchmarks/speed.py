"""Speed of the acteach engine on this machine, with stable-baselines3's A2C beside it when it is installed.

Prints, in one run and on empty caches:

* the full reproduction (the eight experiments, full specs, every core) with 5 seeds and with the book's N seeds:
  each wall time, their ratio, each experiment's worker-seconds and environment steps per second, and how far
  each wall time is from its floor, the worker-seconds divided by the cores;
* the same N-seed reproduction computed by the code of the previous CPU math path (``--baseline``, the commit
  before the vendor-neutral path: MKL's matrix products with ``MKL_CBWR=AVX2``), and the ratio of the two;
* the candidate math paths on the engine's matrix products: MKL as previously pinned, MKL's ``COMPATIBLE``
  branch, and OpenBLAS's Haswell kernels;
* where the time goes: a batch agent's critic fitting against this core's matrix-multiply rate (FLOP-bound), and
  an online update against the cost of dispatching its tensor operations (dispatch-bound);
* online actor-critic at the OSPL-A spec, 6 seeds on 2 cores (at least 5, a multiple of the cores), per core-second
  of training, each timed inside the processes that train: the engine, the readable agent (what the engine buys),
  and SB3 A2C doing the same kind of work as its users would (one env, a [32, 32] network, n_steps 8).

    python benchmarks/speed.py [--seeds 30] [--skip-full] [--baseline REF] [--sb3-steps 20000] [--quick]

Each reproduction trains in a process of its own, on the code it names (this checkout, or the baseline commit
exported from git), so the two paths are measured alike. ``--quick`` trains the experiments' quick versions: a
test of this script, not speed figures.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import acteach  # noqa: F401  (before torch: pins this process's CPU math path, as in the workers)

REPO = Path(__file__).resolve().parents[1]

SB3_SCRIPT = """
import json, sys, time, warnings
import torch
torch.set_num_threads(1)
from stable_baselines3 import A2C
warnings.filterwarnings("ignore")  # after the imports, which set filters of their own
seed, steps = int(sys.argv[1]), int(sys.argv[2])
model = A2C("MlpPolicy", "CartPole-v0", n_steps=8, policy_kwargs=dict(net_arch=[32, 32]), seed=seed, device="cpu")
start = time.perf_counter()  # learn() alone: the interpreter's start and the imports are not SB3's training
model.learn(steps)
print(json.dumps({"steps": steps, "seconds": time.perf_counter() - start}))
"""

READABLE_SCRIPT = """
import json, sys, time
import acteach
from acteach import a2c
from acteach.experiments import get_spec
spec, seed = get_spec("OSPL-A", quick=sys.argv[2] == "quick"), int(sys.argv[1])
start = time.perf_counter()
run = a2c.train(spec, seed)
print(json.dumps({"steps": run.env_steps[-1], "seconds": time.perf_counter() - start}))
"""

REPRODUCTION_SCRIPT = """
import json, os, sys, tempfile, time
os.environ["ACTEACH_CACHE"] = tempfile.mkdtemp(prefix="acteach-speed-")
from acteach.runner import run_many
from acteach.experiments import SPECS
specs = [spec.quick() if sys.argv[2] == "quick" else spec for spec in SPECS.values()]
work = {spec.tag: 0.0 for spec in specs}
def count(spec, seeds, seconds):
    work[spec.tag] += seconds
start = time.perf_counter()
results = run_many(specs, range(int(sys.argv[1])), progress=False, on_task=count)
wall = time.perf_counter() - start
steps = {tag: sum(run.env_steps[-1] for run in experiment.runs if run.env_steps) for tag, experiment in results.items()}
print(json.dumps({"wall": wall, "work": work, "steps": steps}))
"""

PRODUCT_SHAPES = [(5, 3000, 32, 64), (5, 3000, 64, 1), (5, 4000, 32, 32), (5, 200, 60, 60), (30, 8, 32, 32),
                  (30, 20, 32, 256)]
"""(lanes, rows, k, n) of matrix products the engine makes: batch critic layers (BBSPL-A, BMCSP-A), BSHA-A's
layers, online layers (OSPL-A, OSPL3L-A)."""

PRODUCTS_SCRIPT = """
import json, sys, timeit
import numpy as np, torch
torch.set_num_threads(1)
generator = torch.Generator().manual_seed(0)
timings = []
for lanes, rows, k, n in json.loads(sys.argv[1]):
    a, b = torch.randn(lanes, rows, k, generator=generator), torch.randn(lanes, k, n, generator=generator)
    out = torch.empty(lanes, rows, n)
    if sys.argv[2] == "torch":
        work = lambda: torch.bmm(a, b, out=out)
    else:
        from acteach.matmul import matmul
        arrays = a.numpy(), b.numpy(), out.numpy()
        work = lambda: matmul(*arrays[:2], out=arrays[2])
    number = max(3, int(0.2 / max(1e-7, timeit.timeit(work, number=1))))
    timings.append(min(timeit.repeat(work, number=number, repeat=5)) / number)
print(json.dumps(timings))
"""

BASELINE = "04d0013"
"""The last commit on the previous CPU math path: MKL's batched matrix products with ``MKL_CBWR=AVX2``, which MKL
honours on Intel CPUs only."""

TARGET_RATIO, TARGET_SECONDS, TARGET_PATH_RATIO = 3.5, 12 * 60, 1.25
"""The book's N-seed reproduction takes at most 3.5 times the 5-seed one and at most 12 minutes on 2 cores, and
on the vendor-neutral path at most 1.25 times what it took on the previous path on the same machine."""


def reproduction(seeds: int, quick: bool, code: Path = REPO) -> dict:
    """The full reproduction with ``seeds`` seeds, trained by the acteach package in ``code`` on an empty cache:
    {"wall": seconds, "work": worker-seconds by tag, "steps": env steps by tag}."""
    env = dict(os.environ, PYTHONPATH=str(code), ACTEACH_REPLAY="0", ACTEACH_PROGRESS="0")
    done = subprocess.run([sys.executable, "-c", REPRODUCTION_SCRIPT, str(seeds), "quick" if quick else "full"],
                          env=env, cwd=tempfile.gettempdir(), check=True, capture_output=True, text=True)
    return json.loads(done.stdout.splitlines()[-1])


def exported(ref: str, destination: Path) -> Path:
    """The acteach package of commit ``ref``, exported from git into ``destination``."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", ref, "acteach"], check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(destination)], input=archive.stdout, check=True)
    return destination


def full_reproductions(seeds: int, cores: int, baseline: str | None, quick: bool) -> None:
    """The 5-seed and the N-seed full reproductions, compared; and the N-seed one on the baseline's code."""
    runs = {count: reproduction(count, quick) for count in (5, seeds)}
    tags = list(runs[5]["work"])
    print(f"\nfull reproduction ({len(tags)} experiments, full specs, empty cache, {cores} workers)")
    print(f"{'experiment':<14}{'worker s, 5':>13}{f'worker s, {seeds}':>14}{'ratio':>7}{f'env steps, {seeds}':>17}"
          f"{'steps/s':>9}")
    for tag in tags:
        few, many, steps = runs[5]["work"][tag], runs[seeds]["work"][tag], runs[seeds]["steps"][tag]
        print(f"{tag:<14}{few:>13.1f}{many:>14.1f}{many / few:>7.1f}{steps:>17}{steps / many:>9.0f}")
    for count, run in runs.items():
        work = sum(run["work"].values())
        floor = work / cores
        print(f"{count:>2} seeds: {run['wall']:6.1f} s wall; {work:6.1f} worker-seconds, floor {floor:6.1f} s "
              f"(worker-seconds / {cores} cores); wall = floor + {100 * (run['wall'] / floor - 1):.0f}%")
    ratio, wall = runs[seeds]["wall"] / runs[5]["wall"], runs[seeds]["wall"]
    work_ratio = sum(runs[seeds]["work"].values()) / sum(runs[5]["work"].values())
    print(f"{seeds} seeds / 5 seeds: {ratio:.2f}x the wall time (target <= {TARGET_RATIO}x: "
          f"{'met' if ratio <= TARGET_RATIO else 'missed'}), {work_ratio:.2f}x the worker-seconds; {wall / 60:.1f} "
          f"min (target <= {TARGET_SECONDS // 60} min: {'met' if wall <= TARGET_SECONDS else 'missed'})")
    if baseline is None:
        return
    with tempfile.TemporaryDirectory() as folder:
        old = reproduction(seeds, quick, exported(baseline, Path(folder)))
    new = runs[seeds]
    print(f"\n{seeds}-seed reproduction, vendor-neutral path against the previous one ({baseline}, MKL)")
    print(f"{'experiment':<14}{'worker s, MKL':>15}{'worker s, now':>15}{'ratio':>7}")
    for tag in tags:
        print(f"{tag:<14}{old['work'][tag]:>15.1f}{new['work'][tag]:>15.1f}{new['work'][tag] / old['work'][tag]:>7.2f}")
    path_ratio = new["wall"] / old["wall"]
    print(f"wall: {old['wall']:.1f} s on the previous path, {new['wall']:.1f} s now: {path_ratio:.2f}x (target <= "
          f"{TARGET_PATH_RATIO}x: {'met' if path_ratio <= TARGET_PATH_RATIO else 'missed'}); worker-seconds "
          f"{sum(new['work'].values()) / sum(old['work'].values()):.2f}x")


def matrix_products() -> None:
    """The candidate math paths on the engine's matrix products, one thread each, in processes of their own: MKL
    with the previous pin (AVX2, which only Intel CPUs honour), MKL's COMPATIBLE branch, and OpenBLAS's Haswell
    kernels (the pinned path)."""
    paths = {"MKL, AVX2 asked": ("torch", {"MKL_CBWR": "AVX2"}),
             "MKL COMPATIBLE": ("torch", {"MKL_CBWR": "COMPATIBLE"}),
             "OpenBLAS Haswell": ("acteach", {})}
    timings = {}
    for label, (library, variables) in paths.items():
        env = dict(os.environ, PYTHONPATH=str(REPO), **variables)
        done = subprocess.run([sys.executable, "-c", PRODUCTS_SCRIPT, json.dumps(PRODUCT_SHAPES), library], env=env,
                              check=True, capture_output=True, text=True)
        timings[label] = json.loads(done.stdout.splitlines()[-1])
    print("\nmatrix products, microseconds (one thread; (lanes, rows, k, n))")
    print(f"{'shape':<22}" + "".join(f"{label:>19}" for label in paths))
    for index, shape in enumerate(PRODUCT_SHAPES):
        print(f"{str(shape):<22}" + "".join(f"{1e6 * timings[label][index]:>19.1f}" for label in paths))


def where_the_time_goes(quick: bool) -> None:
    """A batch critic fit and an online update, timed in this process as a worker runs them, with few and many
    lanes: a FLOP-bound cost grows with the lanes' arithmetic, a dispatch-bound one stays with the operations."""
    import numpy as np
    import torch

    from acteach.algorithms import fit_critic, lane_groups, update
    from acteach.matmul import matmul
    from acteach.collection import stack_block
    from acteach.lanes import make_agent
    from acteach.runner import BOOK_SEEDS
    from acteach.experiments import get_spec

    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    print("\nwhere the time goes (one core)")
    with torch.inference_mode():
        batch = get_spec("BBSPL-A")
        batch = batch.replace(critic_steps=10 if quick else batch.critic_steps)
        many = len(lane_groups(batch, BOOK_SEEDS)[0])

        def critic_fit(lanes):
            net, _, critic_opt = make_agent(batch, range(lanes))
            block = stack_block([_rows(batch.batch_size, seed) for seed in range(lanes)], batch.batch_size)
            targets = torch.ones(lanes, batch.batch_size)
            return _best_of(lambda: fit_critic(net, critic_opt, block, targets, batch))

        few_seconds, many_seconds = critic_fit(2), critic_fit(many)
        sizes = [4, *batch.hidden, 1]
        flops = 6 * many * batch.batch_size * sum(a * b for a, b in zip(sizes, sizes[1:])) * batch.critic_steps
        widest = max(zip(sizes, sizes[1:]), key=lambda pair: pair[0] * pair[1])
        left = torch.randn(many, batch.batch_size, widest[0]).numpy()
        right = torch.randn(many, widest[0], widest[1]).numpy()
        product = np.empty((many, batch.batch_size, widest[1]), dtype=np.float32)
        peak = 20 * 2 * left.size * widest[1] / _best_of(lambda: [matmul(left, right, out=product) for _ in range(20)])
        print(f"batch critic fitting, BBSPL-A ({batch.batch_size} rows, {batch.critic_steps} critic steps): "
              f"{few_seconds:.3f} s with 2 lanes, {many_seconds:.3f} s with {many}: {many / 2:.1f}x the lanes, "
              f"{many_seconds / few_seconds:.1f}x the time; {flops / many_seconds / 1e9:.1f} GFLOP/s, "
              f"{100 * flops / many_seconds / peak:.0f}% of this core's rate on its widest layer's matrix products "
              f"({peak / 1e9:.1f} GFLOP/s): FLOP-bound")

        online = get_spec("OSPL-A")
        many, repeats = len(BOOK_SEEDS), 50 if quick else 500

        def online_update(lanes):
            agent = make_agent(online, range(lanes))
            chunk = stack_block([_rows(online.batch_size, seed) for seed in range(lanes)], online.batch_size)
            seconds = _best_of(lambda: [update(*agent, chunk, online) for _ in range(repeats)]) / repeats
            return seconds, _count_operations(lambda: update(*agent, chunk, online))

        (few_seconds, operations), (many_seconds, _) = online_update(2), online_update(many)
        print(f"online update, OSPL-A ({online.batch_size} rows): {1e6 * few_seconds:.0f} us with 2 lanes, "
              f"{1e6 * many_seconds:.0f} us with {many}: {many / 2:.0f}x the lanes, {many_seconds / few_seconds:.1f}x "
              f"the time; {operations} tensor operations, {1e6 * few_seconds / operations:.1f} us each with 2 "
              "lanes: dispatch-bound")


def _rows(count: int, seed: int) -> dict:
    """``count`` made-up transitions: the arithmetic of an update does not depend on the values."""
    import numpy as np

    generator = np.random.default_rng(seed)
    return {"obs": generator.normal(size=(count, 4)).astype(np.float32),
            "next_obs": generator.normal(size=(count, 4)).astype(np.float32),
            "actions": generator.integers(0, 2, count), "rewards": np.ones(count, dtype=np.float32),
            "bootstrap_mask": np.ones(count, dtype=np.float32)}


def _best_of(work, tries: int = 5) -> float:
    """The shortest of a few timings: the least disturbed by whatever else this machine does."""
    timings = []
    for _ in range(tries):
        start = time.perf_counter()
        work()
        timings.append(time.perf_counter() - start)
    return min(timings)


def _count_operations(work) -> int:
    """The torch functions and tensor methods that ``work`` calls, each a dispatch."""
    from torch.overrides import TorchFunctionMode

    class Counter(TorchFunctionMode):
        calls = 0

        def __torch_function__(self, func, types, args=(), kwargs=None):
            Counter.calls += 1
            return func(*args, **(kwargs or {}))

    with Counter():
        work()
    return Counter.calls


def main() -> None:
    from acteach.runner import BOOK_SEEDS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=len(BOOK_SEEDS), help="N, the seeds of the larger reproduction")
    parser.add_argument("--baseline", default=BASELINE, help=f"commit of the previous path (default {BASELINE}); "
                                                            "'none' skips it")
    parser.add_argument("--sb3-steps", type=int, default=20_000, help="environment steps per SB3 seed")
    parser.add_argument("--skip-full", action="store_true", help="skip the full reproductions")
    parser.add_argument("--quick", action="store_true", help="quick specs: a test of this script")
    args = parser.parse_args()

    from acteach import cpu
    from acteach.runner import usable_cores

    cores = usable_cores()
    path = ", ".join(f"{name} {value}" for name, value in cpu.math_path().items())
    print(f"machine: {cores} cores, {_cpu_name()}; math path: {path}"
          + (" (quick specs: not speed figures)" if args.quick else ""))
    if not args.skip_full:
        full_reproductions(args.seeds, cores, None if args.baseline == "none" else args.baseline, args.quick)
    matrix_products()
    where_the_time_goes(args.quick)

    online_agents(cores, args.sb3_steps, args.quick)


def online_agents(cores: int, sb3_steps: int, quick: bool) -> None:
    """Online actor-critic at OSPL-A's spec by the engine, the readable agent and SB3's A2C, each timed inside the
    processes that train (neither the interpreters' start nor the imports), with a number of seeds that keeps every
    core busy to the end, and compared per core-second of training."""
    from acteach.experiments import get_spec

    seeds = range(cores * -(-5 // cores))  # at least 5, a multiple of the cores
    online = get_spec("OSPL-A", quick=quick)
    work = []
    wall, results = timed_run([online], seeds, cores, on_task=lambda spec, task_seeds, seconds: work.append(seconds))
    engine = steps_of(results["OSPL-A"]) / sum(work)
    print(f"\nonline actor-critic, OSPL-A, {len(seeds)} seeds on {cores} cores; env steps per core-second of "
          "training, timed inside the training processes:")
    print(f"  acteach engine (lanes, hand-written gradients): {engine:8.0f}  "
          f"({steps_of(results['OSPL-A'])} steps, {sum(work):.1f} worker-s, {wall:.1f} s wall)")
    readable = _per_core_second(READABLE_SCRIPT, [[str(seed), "quick" if quick else "full"] for seed in seeds], cores)
    print(f"  acteach readable agent (torch.nn, autograd):   {readable:8.0f}  (engine / readable: "
          f"{engine / readable:.1f}x)")
    try:
        import stable_baselines3
    except ImportError:
        print("  stable-baselines3 is not installed (pip install -e '.[sb3]'): no comparison")
        return
    theirs = _per_core_second(SB3_SCRIPT, [[str(seed), str(sb3_steps)] for seed in seeds], cores)
    print(f"  SB3 {stable_baselines3.__version__} A2C, one env, [32, 32], n_steps 8, {sb3_steps} steps a seed: "
          f"{theirs:8.0f}  (engine / SB3: {engine / theirs:.1f}x; readable / SB3: {readable / theirs:.1f}x)")


def _per_core_second(script: str, arguments: list[list[str]], cores: int) -> float:
    """Env steps per second of training of ``script`` run once per argument list, ``cores`` processes at a time on
    the pinned CPU math path; each run prints {"steps", "seconds"} as timed inside it."""
    from acteach import cpu

    with cpu.pinned_environment(), ThreadPoolExecutor(cores) as pool:
        runs = list(pool.map(lambda argv: json.loads(subprocess.run(
            [sys.executable, "-c", script, *argv], check=True, capture_output=True, text=True,
            cwd=tempfile.gettempdir(), env=dict(os.environ, PYTHONPATH=str(REPO))).stdout.splitlines()[-1]),
            arguments))
    return sum(run["steps"] for run in runs) / sum(run["seconds"] for run in runs)


def timed_run(specs, seeds, workers, on_task=None):
    """Train in this process's workers on an empty cache; returns (wall seconds, results by tag)."""
    from acteach.runner import run_many

    with tempfile.TemporaryDirectory() as cache:
        os.environ["ACTEACH_CACHE"], os.environ["ACTEACH_REPLAY"] = cache, "0"
        start = time.perf_counter()
        results = run_many(specs, seeds, workers=workers, progress=False, on_task=on_task)
        return time.perf_counter() - start, results


def steps_of(experiment) -> int:
    return sum(run.env_steps[-1] for run in experiment.runs if run.env_steps)


def _cpu_name() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").exists() else []:
        if line.startswith("model name"):
            return line.partition(":")[2].strip()
    return "CPU unknown"


if __name__ == "__main__":
    main()
