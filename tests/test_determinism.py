"""A run is a function of (spec, seed): the same bits when rerun, beside any other runs, on any x86-64 CPU."""

import json
import os
import subprocess
import sys

import pytest

from acteach.algorithms import train
from acteach.cpu import CPUINFO, PINNED_ENVIRONMENT
from acteach.experiments import get_spec

SHORT = {
    "batch": get_spec("BBSPL-A").replace(max_epoch=3, batch_size=400, critic_steps=10),
    "batch_uncut": get_spec("BMCSP-A").replace(max_epoch=3, batch_size=400, critic_steps=10,
                                               quirks={"cut_last_episode": False}),
    "online": get_spec("OSHA-A").replace(max_epoch=2, stage_size=10),
    "two_input": get_spec("OSTWO-H").replace(max_epoch=2, stage_size=10),
}

# An AVX2-only CPU, simulated on an AVX-512 machine: MKL and oneDNN are kept from AVX-512 code paths too (the
# pinned path already keeps ATen, numpy and OpenBLAS from them).
SIMULATED_AVX2 = {"MKL_ENABLE_INSTRUCTIONS": "AVX2", "ONEDNN_MAX_CPU_ISA": "AVX2"}
HAS_AVX512 = "avx512f" in CPUINFO.read_text() if CPUINFO.exists() else False


@pytest.mark.parametrize("kind", SHORT)
def test_rerun_in_the_same_process_is_bit_identical(kind):
    first = [run.result_hash() for run in train(SHORT[kind], [0, 1])]
    assert first == [run.result_hash() for run in train(SHORT[kind], [0, 1])]
    assert first[0] != first[1]


@pytest.mark.parametrize("kind", SHORT)
def test_a_run_does_not_depend_on_what_runs_beside_it(kind):
    together = {run.seed: run.result_hash()
                for run in train(SHORT[kind], [4, 0, 7, 1, 2])}
    assert together[0] == train(SHORT[kind], [0])[0].result_hash()
    assert together[7] == train(SHORT[kind], [7, 3])[0].result_hash()


def hashes_in_subprocess(environment: dict[str, str]) -> dict[str, list[str]]:
    script = ("import json\n"
              "from acteach.algorithms import train\n"
              "from tests.test_determinism import SHORT\n"
              "hashes = {kind: [r.result_hash() for r in train(spec, [0, 3])] for kind, spec in SHORT.items()}\n"
              "print(json.dumps(hashes))\n")
    env = {name: value for name, value in os.environ.items()
           if name not in PINNED_ENVIRONMENT and name not in SIMULATED_AVX2}
    env.update(environment)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    output = subprocess.run([sys.executable, "-c", script], env=env, cwd=root, check=True, capture_output=True,
                            text=True).stdout
    return json.loads(output.splitlines()[-1])


@pytest.mark.slow
@pytest.mark.skipif(not HAS_AVX512, reason="the simulation hides AVX-512, which this CPU does not have")
def test_pinned_runs_are_identical_on_an_avx512_cpu_and_a_simulated_avx2_cpu():
    pinned = hashes_in_subprocess(PINNED_ENVIRONMENT)
    simulated = hashes_in_subprocess({**PINNED_ENVIRONMENT, **SIMULATED_AVX2})
    assert pinned == simulated
    assert pinned == {kind: [run.result_hash() for run in train(spec, [0, 3])] for kind, spec in SHORT.items()}, (
        "this test process is not on the pinned path")
