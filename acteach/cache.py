"""The on-disk cache of finished runs, and the version of the code that files them.

A run is filed under its spec's key, its seed and :func:`code_version`: a hash of what
the training modules compute (not what their docstrings and comments say), of the
library versions and of the pinned CPU environment. Each run is written atomically as
plain JSON with a checksum, so a run killed midway loses only the seeds that had not
finished, and a notebook re-run or a second notebook reuses what is there.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import os
import warnings
from pathlib import Path

from . import cpu, settings
from .record import RunResult
from .specs import ExperimentSpec

FORMAT = "acteach-run/1"
_TRAINING_MODULES = ("algorithms", "cpu")
"""Where a worker's numbers come from: :func:`acteach.algorithms.train`, on the CPU math
path of :mod:`acteach.cpu`."""


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the code that determines a run's numbers (:func:`training_code`)
    and of the versions of the libraries it uses: what a cached run is filed under."""
    import gymnasium
    import numpy
    import torch

    return _code_digest(f"{torch.__version__} {numpy.__version__} "
                        f"{gymnasium.__version__}")


@functools.lru_cache(maxsize=1)
def training_code() -> str:
    """Hash of the code that determines a run's numbers, and of the pinned math path.

    The code is every module of :data:`_TRAINING_MODULES` and every acteach module
    they import, directly or not, found by reading their import statements; of each,
    what it computes (:func:`computed_code`), not what its docstrings and comments say.
    """
    return _code_digest("")


def _code_digest(versions: str) -> str:
    digest = hashlib.sha256()
    for name in sorted(training_modules()):
        digest.update(
            computed_code((Path(__file__).parent / f"{name}.py").read_bytes()).encode())
    digest.update(versions.encode())
    digest.update(json.dumps(cpu.PINNED_ENVIRONMENT, sort_keys=True).encode())
    return digest.hexdigest()[:12]


def training_modules() -> set[str]:
    """The acteach modules a training worker's numbers depend on:
    :data:`_TRAINING_MODULES` and what they import."""
    package = Path(__file__).parent
    modules, todo = set(), list(_TRAINING_MODULES)
    while todo:
        name = todo.pop()
        if name not in modules:
            modules.add(name)
            for node in ast.walk(ast.parse((package / f"{name}.py").read_bytes())):
                if (isinstance(node, ast.ImportFrom) and node.module
                        and node.module.startswith("acteach.")):
                    todo.append(node.module.removeprefix("acteach."))
                # from .x import y, from . import x
                elif isinstance(node, ast.ImportFrom) and node.level == 1:
                    todo.extend([node.module] if node.module
                                else [alias.name for alias in node.names])
    return modules


def computed_code(source: bytes) -> str:
    """A module's syntax tree without its docstrings (any statement that is only a string)
    and, as in every syntax tree, without comments or layout: editing what the code
    says leaves this unchanged. Written out field by field, leaving out empty fields,
    so that Python 3.11 to 3.13 write the same code alike (their ``ast.dump`` differ,
    and 3.12 added fields that are empty in this code)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            statements = getattr(node, field, None)
            if isinstance(statements, list):
                kept = [statement for statement in statements if not (
                    isinstance(statement, ast.Expr)
                    and isinstance(statement.value, ast.Constant)
                    and isinstance(statement.value.value, str))]
                setattr(node, field, kept or ([ast.Pass()] if statements else []))
    return _written_out(tree)


def _written_out(node: object) -> str:
    if isinstance(node, ast.AST):
        fields = [f"{name}={_written_out(value)}" for name, value in ast.iter_fields(node)
                  if value is not None and value != []]
        return f"{type(node).__name__}({', '.join(fields)})"
    if isinstance(node, list):
        return f"[{', '.join(map(_written_out, node))}]"
    return repr(node)


def cache_path(spec: ExperimentSpec, seed: int, directory: Path | None = None) -> Path:
    directory = settings.cache_dir() if directory is None else directory
    return directory / spec.tag / f"{spec.key()}-seed{seed}-{code_version()}.json"


def load_cached(spec: ExperimentSpec, seed: int,
                directory: Path | None = None) -> RunResult | None:
    """The cached run, or None when there is none; a corrupted file is reported,
    removed and recomputed."""
    path = cache_path(spec, seed, directory)
    if not path.exists():
        return None
    try:
        record = json.loads(path.read_text())
        if record.get("format") != FORMAT:
            raise ValueError(f"format is {record.get('format')!r}, expected {FORMAT!r}")
        if record.get("checksum") != _checksum(record.get("result")):
            raise ValueError("checksum does not match its contents")
        result = RunResult.from_dict(record["result"])
    except (ValueError, TypeError, KeyError, AttributeError) as error:
        warnings.warn(f"cache file {path} is corrupted ({error}); "
                      f"recomputing {spec.tag} seed {seed}", RuntimeWarning, stacklevel=3)
        path.unlink(missing_ok=True)
        return None
    return result


def cache_run(spec: ExperimentSpec, result: RunResult,
              directory: Path | None = None) -> Path:
    """Write one run to the cache atomically (a temporary file renamed into place)."""
    path = cache_path(spec, result.seed, directory)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = result.to_dict()
    record = {"format": FORMAT, "spec": spec.to_dict(), "seed": result.seed,
              "code_version": code_version(), "result": payload,
              "checksum": _checksum(payload)}
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    temporary.write_text(json.dumps(record))
    os.replace(temporary, path)
    return path


def _checksum(payload: object) -> str:
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()
