"""Train a cheap subset of the book's runs on this machine and compare them with the book's result hashes.

Usage::

    .venv/bin/python scripts/check_hashes.py [--summary FILE]

The subset is :func:`acteach.provenance.check_specs` (the quick version of every experiment and variant) with
the seeds :data:`acteach.provenance.CHECK_SEEDS`, trained from scratch (no cache, no replay). The script prints
this machine's CPU (vendor, model, whether it has AVX-512), the CPU math path its libraries report, and which runs
give the book's bits and which do not. ``--summary`` appends the same as Markdown to FILE (a GitHub job summary,
``$GITHUB_STEP_SUMMARY``). It exits with 0 when every run matches, 1 otherwise: a run differs or the book recorded
no hash for it.
"""

from __future__ import annotations

import argparse
import platform
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from acteach import cpu, provenance, runner  # noqa: E402


def cpu_model() -> str:
    """The CPU's vendor, model name, family and model numbers (a virtual machine's model name may not name the
    generation: AMD family 23 is Zen 1 and 2, family 25 Zen 3 and 4) and AVX-512 support, as Linux reports them
    (``/proc/cpuinfo``)."""
    fields: dict[str, str] = {}
    try:
        for line in cpu.CPUINFO.read_text(encoding="utf-8").splitlines():
            name, _, value = line.partition(":")
            fields.setdefault(name.strip(), value.strip())
    except OSError:
        pass
    avx512 = "with AVX-512" if "avx512f" in fields.get("flags", "").split() else "without AVX-512"
    name = fields.get("model name", platform.processor() or "?")
    family = f"family {fields.get('cpu family', '?')} model {fields.get('model', '?')}"
    return f"{fields.get('vendor_id', '?')}, {name} ({family}), {avx512}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--summary", type=Path, help="append the verdict as Markdown to this file")
    args = parser.parse_args()
    path = ", ".join(f"{name} {value}" for name, value in cpu.math_path().items())
    print(f"CPU: {cpu_model()}\nmath path as the libraries report it: {path}")
    print(provenance.environment_report())
    specs = provenance.check_specs()
    print(f"training {len(specs)} quick specs x seeds {provenance.CHECK_SEEDS.start}-"
          f"{provenance.CHECK_SEEDS.stop - 1}, no cache ...", flush=True)
    results = runner.run_many(specs, provenance.CHECK_SEEDS, use_cache=False, progress=False)
    comparison = provenance.compare_hashes(results)
    print(comparison.text())
    matched = len(comparison.matching) == comparison.runs
    if args.summary:
        others = comparison.runs - len(comparison.matching)
        verdict = ("every run gives the book's bits" if matched else
                   f"{others} of {comparison.runs} runs do not give the book's bits")
        with args.summary.open("a", encoding="utf-8") as summary:
            summary.write(f"### Run hashes on this runner\n\n* CPU: {cpu_model()}\n* math path: {path}\n"
                          f"* verdict: **{verdict}**\n\n```\n{comparison.text()}\n```\n")
    return 0 if matched else 1


if __name__ == "__main__":
    sys.exit(main())
