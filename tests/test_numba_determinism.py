"""No ``fastmath`` numba kernel is called from another kernel.

Why: numba compiles a kernel's callees into libraries of their own and links a copy of
their code into the caller, whose linked module is optimised again. In a process
that compiles, the caller ran the callee's own compiled code; in a process that loads
the caller from the cache (``cache=True``), it runs the caller's re-optimised copy.
Under ``fastmath`` (reassociation allowed) the two copies round differently: the
refinement's capsule distances (``ambicap.refine._kernels._capsule_min``, then
fastmath, called from ``residuals_kernel``) differed by 1e-15 on the first frame, and
the chaotic tracker turned that into jumpturn2 oracle MPJPE 66.9 mm on a fresh compile
against 59.1 mm with a warm cache (docs/decisions/speed.md, "numba cache"). Without
``fastmath`` a re-optimisation keeps IEEE results, so fresh and cached runs are
bit-identical; top-level fastmath kernels called from Python have a single copy.

The check is on the source (a subprocess fresh-vs-cached comparison takes minutes).
"""

from __future__ import annotations

import ast
from pathlib import Path

import ambicap

ROOT = Path(ambicap.__file__).parent


def _jit_options(node: ast.FunctionDef) -> dict | None:
    """The keyword options of a ``@njit(...)`` / ``@nb.njit(...)`` / ``@jit(...)`` decorator, None when not jitted."""
    for dec in node.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", None)
        if name in ("njit", "jit"):
            opts = {}
            for kw in dec.keywords if isinstance(dec, ast.Call) else []:
                try:
                    opts[kw.arg] = ast.literal_eval(kw.value)
                except ValueError:
                    opts[kw.arg] = True  # a non-literal option: assume set
            return opts
    return None


def fastmath_callees(sources: dict[str, str]) -> list[str]:
    """``"module: caller -> callee"`` for each jitted function calling a separately compiled fastmath one."""
    fastmath: set[str] = set()
    jitted: list[tuple[str, ast.FunctionDef]] = []
    for mod, src in sources.items():
        for node in ast.walk(ast.parse(src)):
            if isinstance(node, ast.FunctionDef) and (opts := _jit_options(node)) is not None:
                jitted.append((mod, node))
                # inline="always" is inlined in numba's IR and compiled with the caller's flags: one copy.
                if opts.get("fastmath") and opts.get("inline") != "always":
                    fastmath.add(node.name)
    bad = []
    for mod, fn in jitted:
        for call in ast.walk(fn):
            if isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id in fastmath:
                bad.append(f"{mod}: {fn.name} -> {call.func.id}")
    return bad


def test_detector_flags_a_fastmath_callee():
    src = (
        "import numba as nb\n"
        "@nb.njit(cache=True, fastmath=True)\n"
        "def inner(x):\n    return x + 1.0\n"
        "@nb.njit(cache=True)\n"
        "def outer(x):\n    return inner(x)\n"
        "@nb.njit(cache=True, fastmath=True, inline='always')\n"
        "def inlined(x):\n    return x\n"
        "@nb.njit(cache=True)\n"
        "def outer2(x):\n    return inlined(x)\n"
    )
    assert fastmath_callees({"m": src}) == ["m: outer -> inner"]


def test_no_fastmath_kernel_is_called_from_another_kernel():
    sources = {str(p.relative_to(ROOT.parent)): p.read_text() for p in sorted(ROOT.rglob("*.py"))}
    assert fastmath_callees(sources) == []
