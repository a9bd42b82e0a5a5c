"""``scripts/check_hashes.py`` names the CPU it ran on, so that a runner's summary says
which processor its verdict is about."""

import importlib.util
from pathlib import Path

import pytest

from acteach import cpu

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "check_hashes.py"


@pytest.fixture(scope="module")
def check_hashes():
    spec = importlib.util.spec_from_file_location("check_hashes", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize("vendor, name, family, model, flags, expected", [
    ("AuthenticAMD", "AMD EPYC", 25, 1, "fpu avx2 fma",
     "AuthenticAMD, AMD EPYC (family 25 model 1), without AVX-512"),
    ("GenuineIntel", "Intel(R) Xeon(R) Platinum 8375C", 6, 106, "fpu avx2 fma avx512f",
     "GenuineIntel, Intel(R) Xeon(R) Platinum 8375C (family 6 model 106), with AVX-512"),
])
def test_the_cpu_is_named_by_vendor_model_family_and_avx512(
        check_hashes, monkeypatch, tmp_path, vendor, name, family, model, flags, expected
):
    cpuinfo = tmp_path / "cpuinfo"
    # Two processors: the first one's fields are the ones reported.
    block = (f"processor\t: {{}}\nvendor_id\t: {vendor}\ncpu family\t: {family}\n"
             f"model\t\t: {model}\nmodel name\t: {name}\nflags\t\t: {flags}\n\n")
    cpuinfo.write_text(block.format(0) + block.format(1).replace(name, "other"))
    monkeypatch.setattr(cpu, "CPUINFO", cpuinfo)
    assert check_hashes.cpu_model() == expected


def test_a_machine_without_cpuinfo_is_named_unknown_rather_than_failing(
        check_hashes, monkeypatch, tmp_path):
    monkeypatch.setattr(cpu, "CPUINFO", tmp_path / "missing")
    assert check_hashes.cpu_model().startswith("?, ")
