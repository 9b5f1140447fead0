"""The layer order: what each part of the package may import, checked statically
(import-linter's contracts in pyproject.toml) and at import time."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_are_kept():
    out = subprocess.run(
        [sys.executable, "-c", "from importlinter.cli import lint_imports; "
         "raise SystemExit(lint_imports(no_cache=True))"],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stdout[-3000:]
    assert "0 broken" in out.stdout


def _loaded_after(module: str, heavy: tuple[str, ...]) -> list[str]:
    code = (
        f"import sys, json, {module}; "
        f"print(json.dumps([m for m in {list(heavy)!r} if m in sys.modules]))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize(
    ("module", "absent"),
    [
        ("dyngrasp.pipeline.controller", ("pybullet", "matplotlib", "torch")),
        ("dyngrasp.motions", ("matplotlib", "torch")),
        ("dyngrasp.options", ("pybullet", "numba", "matplotlib", "scipy", "torch")),
        ("dyngrasp.pipeline.methods", ("pybullet", "numba", "matplotlib", "torch")),
    ],
)
def test_importing_a_module_leaves_heavy_libraries_out(module, absent):
    assert _loaded_after(module, absent) == []
