"""Architecture rules of the ``ambicap`` package, checked on the source (AST), not by importing it.

Rules
-----
(a) No module is longer than :data:`MAX_LINES` lines.
(b) The import graph between sub-packages (``ambicap.X -> ambicap.Y``, with
    top-level modules such as ``ambicap.cli`` and the root package ``ambicap``
    as nodes of their own) is a DAG. Every ``import`` and ``from ... import``
    of every module counts, relative ones and those inside functions or under
    ``if TYPE_CHECKING:`` included: a deferred import hides a cycle from the
    interpreter, not from the design. A package importing its own modules is
    not an edge.
(d) Within and across sub-packages, the graph of the modules themselves is a
    DAG too, package ``__init__`` modules left out (they re-export their
    modules' names, so a module naming its own package's API is not a cycle
    of the design): two modules that import each other, even deferred, cannot
    be read or changed apart.
(c) The tracking path (:data:`TRACKING_PATH`) does not reach ``ambicap.eval``,
    directly or through other sub-packages: tracking must run without the
    evaluation code.
(e) No module writes into another object's internals: no assignment target
    (``=``, ``+=``, annotated, ``for`` and ``with`` targets, tuple elements)
    is an attribute of an attribute (``a.b.c = ...``, ``self.a.b = ...``) or
    a private attribute of anything but ``self`` / ``cls``
    (``x._private = ...``). Stages hand each other values (a cue front end's
    :class:`~ambicap.cues.CueFeedback`, a filter's ``recentre``) instead of
    reaching into each other's state. Allowed writes are in
    :data:`ALLOWED_WRITES`, each with its reason.

Violations that exist today and are being removed are allow-listed in
:data:`KNOWN_LONG`, :data:`KNOWN_CYCLES` and :data:`KNOWN_EVAL_IMPORTS`; each
entry is an ``xfail(strict=False)`` test that passes (XPASS) once it is fixed,
and the lists are to be emptied then. Any violation not listed fails.

Run ``python -m tests.test_architecture [--dot] [PACKAGE_DIR]`` to print the
sub-package import graph (``--dot``: Graphviz), its cycles and long modules.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "ambicap"
MAX_LINES = 700
TRACKING_PATH = (
    "ambicap.tracker",
    "ambicap.cues",
    "ambicap.filters",
    "ambicap.likelihood",
    "ambicap.ik",
    "ambicap.body",
    "ambicap.cameras",
)
EVAL = "ambicap.eval"

# Allowed violations (none today). Modules by dotted name; cycles as the set
# of sub-packages of one strongly connected component of the graph.
KNOWN_LONG: set[str] = set()
KNOWN_CYCLES: set[frozenset[str]] = set()
KNOWN_EVAL_IMPORTS: set[str] = set()
#: Writes of rule (e) that are allowed: (module, target as written) -> why.
ALLOWED_WRITES: dict[tuple[str, str], str] = {}


def module_name(path: Path, package_dir: Path = PACKAGE_DIR) -> str:
    """Dotted name of the module at ``path`` (a file under ``package_dir``)."""
    parts = list(path.relative_to(package_dir.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def iter_modules(package_dir: Path = PACKAGE_DIR) -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    return {module_name(p, package_dir): p for p in sorted(package_dir.rglob("*.py"))}


def imported_modules(path: Path, name: str, known: set[str]) -> set[str]:
    """Dotted names of the modules (or packages) that module ``name`` at ``path`` imports.

    Relative imports are resolved against the module's package; ``from P
    import n`` names the submodule ``P.n`` when there is one, else ``P``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    base = name.split(".") if is_package else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                anchor = base[: len(base) - (node.level - 1)]
                target = ".".join(anchor + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                out.add(sub if sub in known else target)
    return out


def node_of(module: str) -> str:
    """Graph node of a module: its sub-package ``ambicap.X``, or ``ambicap`` for the root package."""
    return ".".join(module.split(".")[:2])


def import_graph(package_dir: Path = PACKAGE_DIR) -> tuple[dict[str, set[str]], dict[tuple[str, str], set[str]]]:
    """The sub-package import graph.

    Returns
    -------
    edges : node -> the nodes it imports (no self edges).
    why : (node, node) -> the importing modules, for the report.
    """
    modules = iter_modules(package_dir)
    root = package_dir.name
    known = set(modules)
    edges: dict[str, set[str]] = defaultdict(set)
    why: dict[tuple[str, str], set[str]] = defaultdict(set)
    for name, path in modules.items():
        src = node_of(name)
        edges.setdefault(src, set())
        for target in imported_modules(path, name, known):
            if target != root and not target.startswith(root + "."):
                continue
            dst = node_of(target)
            if dst != src:
                edges[src].add(dst)
                why[(src, dst)].add(name)
    return dict(edges), dict(why)


def strongly_connected(edges: dict[str, set[str]]) -> list[frozenset[str]]:
    """Strongly connected components with more than one node (Tarjan, SIAM J. Comput. 1(2), 1972)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[frozenset[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.add(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(frozenset(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return found


def reachable(edges: dict[str, set[str]], start: str) -> set[str]:
    """Nodes reachable from ``start`` (``start`` excluded)."""
    seen: set[str] = set()
    todo = list(edges.get(start, ()))
    while todo:
        v = todo.pop()
        if v not in seen:
            seen.add(v)
            todo.extend(edges.get(v, ()))
    seen.discard(start)
    return seen


def module_cycles(package_dir: Path = PACKAGE_DIR) -> list[frozenset[str]]:
    """Import cycles between single modules (not asserted: sub-packages may be tangled inside)."""
    modules = iter_modules(package_dir)
    known = set(modules)
    edges = {n: {t for t in imported_modules(p, n, known) if t in known and t != n} for n, p in modules.items()}
    return strongly_connected(edges)


def module_graph(package_dir: Path = PACKAGE_DIR) -> dict[str, set[str]]:
    """Module -> the modules of the package it imports, package ``__init__`` modules left out (rule d)."""
    modules = iter_modules(package_dir)
    plain = {m for m, p in modules.items() if p.name != "__init__.py"}
    return {m: {t for t in imported_modules(modules[m], m, set(modules)) if t in plain and t != m} for m in plain}


def _assigned(node: ast.AST) -> list[ast.expr]:
    """The targets a statement assigns to, tuple and list elements and starred ones unpacked."""
    if isinstance(node, ast.Assign):
        todo = list(node.targets)
    elif isinstance(node, (ast.AugAssign, ast.AnnAssign, ast.For, ast.AsyncFor, ast.comprehension, ast.NamedExpr)):
        todo = [node.target]
    elif isinstance(node, ast.withitem) and node.optional_vars is not None:
        todo = [node.optional_vars]
    else:
        return []
    out = []
    while todo:
        t = todo.pop()
        if isinstance(t, (ast.Tuple, ast.List)):
            todo.extend(t.elts)
        elif isinstance(t, ast.Starred):
            todo.append(t.value)
        else:
            out.append(t)
    return out


def foreign_writes(package_dir: Path = PACKAGE_DIR) -> dict[tuple[str, str], list[int]]:
    """Writes into another object's internals (rule (e)): (module, target as written) -> line numbers."""
    out: dict[tuple[str, str], list[int]] = defaultdict(list)
    for name, path in iter_modules(package_dir).items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            for t in _assigned(node):
                if not isinstance(t, ast.Attribute):
                    continue
                own = isinstance(t.value, ast.Name) and t.value.id in ("self", "cls")
                if isinstance(t.value, ast.Attribute) or (t.attr.startswith("_") and not own):
                    out[(name, ast.unparse(t))].append(t.lineno)
    return dict(out)


def long_modules(package_dir: Path = PACKAGE_DIR, limit: int = MAX_LINES) -> dict[str, int]:
    """Modules over ``limit`` lines: dotted name -> line count."""
    counts = {n: len(p.read_text(encoding="utf-8").splitlines()) for n, p in iter_modules(package_dir).items()}
    return {n: c for n, c in counts.items() if c > limit}


_XFAIL_KNOWN = pytest.mark.xfail(strict=False, reason="known violation, being removed")


def _known(allowed: set, item) -> list:
    """``item`` as a test parameter, marked xfail when it is allow-listed."""
    return [pytest.param(item, marks=_XFAIL_KNOWN)] if item in allowed else [item]


_GRAPH, _WHY = import_graph()


def _explain_cycle(comp: frozenset[str]) -> str:
    lines = [f"import cycle between {', '.join(sorted(comp))}:"]
    for (a, b), mods in sorted(_WHY.items()):
        if a in comp and b in comp:
            lines.append(f"  {a} -> {b} (in {', '.join(sorted(mods))})")
    return "\n".join(lines)


@pytest.mark.parametrize("module", [p for m in sorted(iter_modules()) for p in _known(KNOWN_LONG, m)])
def test_module_is_short(module):
    path = iter_modules()[module]
    n = len(path.read_text(encoding="utf-8").splitlines())
    assert n <= MAX_LINES, f"{path}: {n} lines, more than {MAX_LINES}"


def test_no_new_import_cycle():
    new = [c for c in strongly_connected(_GRAPH) if not any(c <= k for k in KNOWN_CYCLES)]
    assert not new, "\n".join(_explain_cycle(c) for c in new)


def test_known_cycles_are_still_there():
    """An allowed cycle that is gone must leave the allow-list (which is empty today)."""
    gone = [c for c in KNOWN_CYCLES if not any(len(c & comp) > 1 for comp in strongly_connected(_GRAPH))]
    assert not gone, f"remove from KNOWN_CYCLES: {gone}"


def test_no_module_level_import_cycle():
    cycles = strongly_connected(module_graph())
    assert not cycles, "module import cycles: " + "; ".join(" <-> ".join(sorted(c)) for c in cycles)


def test_module_graph_sees_a_cycle_between_two_modules(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    for path, text in {
        "__init__.py": "",
        "sub/__init__.py": "from .a import f\n",
        "sub/a.py": "def f():\n    from .b import g\n    return g\n",
        "sub/b.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .a import f\n",
    }.items():
        (pkg / path).write_text(text)
    assert strongly_connected(module_graph(pkg)) == [frozenset({"pkg.sub.a", "pkg.sub.b"})]


@pytest.mark.parametrize("package", [p for t in TRACKING_PATH for p in _known(KNOWN_EVAL_IMPORTS, t)])
def test_tracking_path_does_not_import_eval(package):
    direct = EVAL in _GRAPH.get(package, set())
    via = reachable(_GRAPH, package)
    assert EVAL not in via, (
        f"{package} imports {EVAL}"
        + (f" directly (in {', '.join(sorted(_WHY[(package, EVAL)]))})" if direct else "")
        + f"; it reaches {', '.join(sorted(via))}"
    )


def test_no_module_writes_into_another_objects_internals():
    writes = foreign_writes()
    new = {k: lines for k, lines in writes.items() if k not in ALLOWED_WRITES}
    assert not new, "writes into another object's internals (return a value, or give the object a method):\n" + (
        "\n".join(f"  {m}: {target} = ... (line {', '.join(map(str, lines))})" for (m, target), lines in new.items())
    )


def test_allowed_writes_are_still_there():
    gone = [k for k in ALLOWED_WRITES if k not in foreign_writes()]
    assert not gone, f"remove from ALLOWED_WRITES: {gone}"


def test_foreign_writes_are_seen_in_every_kind_of_target(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "m.py").write_text(
        "class A:\n"
        "    def f(self, x, y):\n"
        "        self._own = 1\n"
        "        self.public = x.public = 2\n"
        "        self.tracker.state = 3\n"
        "        x._hidden += 4\n"
        "        a, (y.inner.deep, b) = 1, (2, 3)\n"
        "        for x.c.d in []:\n"
        "            pass\n"
        "        y.e: int = 5\n"
        "        cls._shared = 6\n"
    )
    assert foreign_writes(pkg) == {
        ("pkg.m", "self.tracker.state"): [5],
        ("pkg.m", "x._hidden"): [6],
        ("pkg.m", "y.inner.deep"): [7],
        ("pkg.m", "x.c.d"): [8],
    }


def test_graph_of_the_package_is_read():
    assert {"ambicap.body", "ambicap.filters", "ambicap.likelihood"} <= _GRAPH["ambicap.tracker"]
    assert "ambicap.body" in _GRAPH["ambicap.mocap"]


def test_graph_sees_relative_and_deferred_imports(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "a").mkdir(parents=True)
    (pkg / "b").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a" / "__init__.py").write_text("from .x import f\n")
    (pkg / "a" / "x.py").write_text("def f():\n    from ..b import y\n    return y\n")
    (pkg / "b" / "__init__.py").write_text("")
    (pkg / "b" / "y.py").write_text("from pkg.a import x\n")
    (pkg / "c.py").write_text("from . import a\nimport pkg.b.y\n")
    edges, _ = import_graph(pkg)
    assert edges == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.a"}, "pkg.c": {"pkg.a", "pkg.b"}}
    assert strongly_connected(edges) == [frozenset({"pkg.a", "pkg.b"})]
    assert reachable(edges, "pkg.c") == {"pkg.a", "pkg.b"}


def main(argv: list[str]) -> None:
    """Print the sub-package import graph, its cycles and the long modules of a package."""
    dot = "--dot" in argv
    args = [a for a in argv if a != "--dot"]
    package_dir = Path(args[0]).resolve() if args else PACKAGE_DIR
    edges, why = import_graph(package_dir)
    if dot:
        print("digraph ambicap {")
        for a in sorted(edges):
            for b in sorted(edges[a]):
                print(f'  "{a}" -> "{b}";')
        print("}")
        return
    for a in sorted(edges):
        print(a)
        for b in sorted(edges[a]):
            print(f"  -> {b}  ({', '.join(sorted(why[(a, b)]))})")
    print()
    cycles = strongly_connected(edges)
    print("cycles:" if cycles else "cycles: none")
    for c in cycles:
        lines = [f"  {', '.join(sorted(c))}"]
        lines += [f"    {a} -> {b}" for a, b in sorted(why) if a in c and b in c]
        print("\n".join(lines))
    print("module-level cycles:", [sorted(c) for c in module_cycles(package_dir)] or "none")
    print("tracking path reaching ambicap.eval:", [t for t in TRACKING_PATH if EVAL in reachable(edges, t)] or "none")
    print(f"modules over {MAX_LINES} lines:", long_modules(package_dir) or "none")


if __name__ == "__main__":
    main(sys.argv[1:])
