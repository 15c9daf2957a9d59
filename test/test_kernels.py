"""The model's numba kernels take a handful of records, not long flat argument lists (issue 14)."""

from __future__ import annotations

import ast
from pathlib import Path

MODEL = Path(__file__).resolve().parents[1] / "fingertip_sim" / "model"
MAX_PARAMETERS = 12
_DECORATORS = {"njit", "jit"}


def _is_kernel(decorator: ast.expr) -> bool:
    """``@njit``, ``@njit(...)``, ``@numba.njit``, ``@numba.jit(...)``."""
    f = decorator.func if isinstance(decorator, ast.Call) else decorator
    name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else ""
    return name in _DECORATORS


def kernels() -> dict[str, int]:
    """Every numba kernel under fingertip_sim/model, as ``path:line name``, with its parameter count."""
    out: dict[str, int] = {}
    for path in sorted(MODEL.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.FunctionDef) and any(_is_kernel(d) for d in node.decorator_list):
                a = node.args
                count = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None)
                out[f"{path.relative_to(MODEL)}:{node.lineno} {node.name}"] = count + (a.kwarg is not None)
    return out


def test_the_kernels_are_found() -> None:
    # guards the test below against a detector that finds nothing
    found = kernels()
    assert len(found) >= 30, found
    assert any(k.endswith(" bundle_run") for k in found)


def test_no_kernel_takes_more_than_twelve_parameters() -> None:
    long = {k: n for k, n in kernels().items() if n > MAX_PARAMETERS}
    assert not long, f"group these kernels' arguments into records (tiers/surface/layout.py): {long}"
