"""The package imports only downward (docs/architecture.md, "Layers").

Every module of ``trimopt`` has a layer; a module may import modules of its own or a lower layer,
never a higher one, and the modules of one layer import each other without cycles. Imports inside
functions are refused too (they hid cycles before the restructure), except the listed ones, which
load optional or heavy third-party code only when it is used. A new module must be given a layer
here — the failure message says so — which is the moment to decide where it belongs.

Code that is imported only when it is used is named by a deferred target, a string
``"trimopt.module:attribute"`` resolved by :func:`trimopt.deferred.resolve` (the CLI's command
table, the providers' route table). Such strings are checked exactly like imports: the module must
exist and define the attribute, lie in the naming module's layer or below, and the strings are edges
of the import graph in the cycle check. Only :mod:`trimopt.deferred` (and the two lazy packages
listed) may import by a computed name, so no import escapes these checks.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "trimopt"

#: Layer of each module or package prefix (longest prefix wins), lowest first.
LAYERS = {
    # 0 core: no physics, used by everything
    "trimopt": 0, "trimopt.deferred": 0, "trimopt.errors": 0, "trimopt.frames": 0, "trimopt.units": 0, "trimopt.tables": 0, "trimopt.threads": 0,
    "trimopt.atmosphere": 0, "trimopt.aircraft": 0,
    # 1 disciplines
    "trimopt.aero": 1, "trimopt.structure": 1,
    # 2 coupled disciplines and external programs
    "trimopt.fsi": 2, "trimopt.elastic": 2, "trimopt.external": 2,
    # 3 flight mechanics
    "trimopt.flight": 3,
    # 4 file formats: files -> dataclasses (no solvers)
    "trimopt.io": 4, "trimopt.avl": 4, "trimopt.nastran": 4,
    # 5 trim problem and solvers
    "trimopt.trim": 5,
    # 6 assembly of runnable cases
    "trimopt.case": 6, "trimopt.analysis": 6, "trimopt.avl.case": 6, "trimopt.avl.report": 6, "trimopt.avl.analysis": 6,
    "trimopt.nastran.case": 6,
    # 7 studies and figures
    "trimopt.study": 7, "trimopt.plots": 7, "trimopt.post": 7,
    # 8 programs: command line and worker entry points
    "trimopt.cli": 8, "trimopt.avl.cli": 8, "trimopt.nastran.cli": 8, "trimopt.external.worker": 8,
}

#: Function-level imports of trimopt modules that are allowed, with the reason.
LAZY_ALLOWED = {
    ("trimopt", "importlib"): "the lazy public API of trimopt/__init__.py",
    **{("trimopt.external.worker", m): "the worker's failure switches answer before the solvers load "
       "(the timeout tests give it 1 s)" for m in ("trimopt.aero.base", "trimopt.aero.vlm_model", "trimopt.aircraft",
                                                   "trimopt.errors", "trimopt.structure.wing",
                                                   "trimopt.io.model_file")},
}


#: Modules that may import by a computed name (importlib), with the reason.
DYNAMIC_IMPORTS = {
    "trimopt.deferred": "resolves the deferred targets, which this test checks",
    "trimopt": "the lazy public API of trimopt/__init__.py",
    "trimopt.external": "the lazy public names of the external package (its worker starts without CasADi)",
}

#: A deferred target: ``"trimopt.module:attribute"`` (the form trimopt.deferred.resolve accepts).
TARGET = re.compile(r"(trimopt(?:\.[A-Za-z_]\w*)*):([A-Za-z_]\w*)")


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def layer_of(name: str) -> int | None:
    best, layer = -1, None
    for prefix, lay in LAYERS.items():
        if (name == prefix or name.startswith(prefix + ".")) and len(prefix) > best:
            best, layer = len(prefix), lay
    return layer


def _type_checking_block(node) -> bool:
    test = getattr(node, "test", None)
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING")
        or (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"))


def module_path(name: str) -> Path | None:
    """The file of module ``name`` (``.py`` or a package's ``__init__.py``), None if there is none."""
    base = PACKAGE.parent / name.replace(".", "/")
    for cand in (base.with_suffix(".py"), base / "__init__.py"):
        if cand.is_file():
            return cand
    return None


def module_level_names(path: Path) -> set[str]:
    """Names a module defines at module level (functions, classes, assignments, imports), also inside
    top-level ``if``/``try`` blocks."""
    names: set[str] = set()

    def visit(body):
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                    names.update(n.id for n in ast.walk(target) if isinstance(n, ast.Name))
            elif isinstance(node, (ast.Import, ast.ImportFrom)):
                names.update((a.asname or a.name).split(".")[0] for a in node.names)
            elif isinstance(node, (ast.If, ast.Try)):
                visit(node.body)
                visit(node.orelse)
                for handler in getattr(node, "handlers", ()):
                    visit(handler.body)

    visit(ast.parse(path.read_text(encoding="utf-8")).body)
    return names


def deferred_targets(source: str):
    """``(module, attribute, line)`` of every deferred-target string in ``source``."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = TARGET.fullmatch(node.value)
            if m:
                out.append((m.group(1), m.group(2), node.lineno))
    return out


def deferred_problems(me: str, targets) -> list[str]:
    """What is wrong with the deferred ``targets`` named by module ``me``: a missing module or
    attribute, or a higher layer than ``me``'s."""
    problems = []
    mine = layer_of(me)
    for module, attr, line in targets:
        path = module_path(module)
        if path is None:
            problems.append(f"{module}:{attr} (line {line}) names a missing module")
            continue
        if attr not in module_level_names(path):
            problems.append(f"{module}:{attr} (line {line}): {module} defines no {attr!r} at module level")
        lay = layer_of(module)
        if lay is None or mine is None or lay > mine:
            problems.append(f"{module}:{attr} (line {line}) is in layer {lay}, above {me} (layer {mine})")
    return problems


def imports_of(path: Path):
    """``(imported trimopt module, line, at module level)`` for every import of ``path``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    me = module_name(path)
    out = []

    def visit(node, top: bool):
        for child in ast.iter_child_nodes(node):
            if _type_checking_block(child):
                continue  # types only: never executed
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                visit(child, False)
                continue
            if isinstance(child, ast.Import):
                for alias in child.names:
                    if alias.name.startswith("trimopt"):
                        out.append((alias.name, child.lineno, top))
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                if child.module.startswith("trimopt"):
                    for alias in child.names:  # `from trimopt.x import y` may import the submodule y
                        sub = f"{child.module}.{alias.name}"
                        target = sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists() or \
                            (PACKAGE.parent / sub.replace(".", "/")).is_dir() else child.module
                        out.append((target, child.lineno, top))
            visit(child, top)

    visit(tree, True)
    return me, out


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_every_module_has_a_layer(path):
    name = module_name(path)
    assert layer_of(name) is not None, f"{name} has no layer: add it to LAYERS in {__file__}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_only_downward(path):
    me, imports = imports_of(path)
    mine = layer_of(me)
    upward = [(t, line, layer_of(t)) for t, line, _ in imports if layer_of(t) is not None and layer_of(t) > mine]
    assert not upward, f"{me} (layer {mine}) imports higher layers: " + ", ".join(
        f"{t} (layer {lay}, line {line})" for t, line, lay in upward)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_no_function_level_imports_of_trimopt(path):
    me, imports = imports_of(path)
    lazy = [(t, line) for t, line, top in imports if not top and (me, t) not in LAZY_ALLOWED]
    assert not lazy, f"{me} imports trimopt modules inside functions: " + ", ".join(
        f"{t} (line {line})" for t, line in lazy)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_deferred_targets_like_imports(path):
    """Every ``"trimopt.module:attribute"`` string names existing code in this layer or below."""
    me = module_name(path)
    problems = deferred_problems(me, deferred_targets(path.read_text(encoding="utf-8")))
    assert not problems, f"{me}: deferred targets: " + "; ".join(problems)


def test_deferred_target_checks_can_fail():
    """The check above refuses a higher layer, a missing module and a missing attribute."""
    source = ('COMMANDS = {"a": "trimopt.cli.trim:cmd_trim", "b": "trimopt.no_such_module:f",\n'
              '            "c": "trimopt.aero.base:no_such_name", "d": "trimopt.aero.base:AeroModelBase"}\n')
    targets = deferred_targets(source)
    assert [t[:2] for t in targets] == [("trimopt.cli.trim", "cmd_trim"), ("trimopt.no_such_module", "f"),
                                        ("trimopt.aero.base", "no_such_name"), ("trimopt.aero.base", "AeroModelBase")]
    problems = deferred_problems("trimopt.case.providers", targets)
    assert len(problems) == 3, problems
    assert "layer 8, above trimopt.case.providers (layer 6)" in problems[0]
    assert "missing module" in problems[1] and "no 'no_such_name'" in problems[2]
    assert deferred_problems("trimopt.cli", targets[:1]) == []


def test_registries_are_found():
    """The registries this test is meant to see are seen (a renamed table must not drop out silently)."""
    found = {f"{m}:{a}" for path in MODULES for m, a, _ in deferred_targets(path.read_text(encoding="utf-8"))}
    for target in ("trimopt.cli.trim:cmd_trim", "trimopt.avl.cli:trim_avl", "trimopt.nastran.cli:trim",
                   "trimopt.case.elastic:elastic_model", "trimopt.external.config:external_provider",
                   "trimopt.avl.convert:cdcl_strip_polars"):
        assert target in found


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_by_computed_name_only_in_deferred(path):
    """importlib / __import__ only where listed: every other deferred import is a checked target."""
    me = module_name(path)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    uses = [node.lineno for node in ast.walk(tree)
            if (isinstance(node, ast.Import) and any(a.name.split(".")[0] == "importlib" for a in node.names))
            or (isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "importlib")
            or (isinstance(node, ast.Name) and node.id == "__import__")]
    assert not uses or me in DYNAMIC_IMPORTS, (
        f"{me} imports by a computed name (lines {uses}): name the code as a deferred target "
        "'trimopt.module:attribute' and call trimopt.deferred.resolve")


def test_no_import_cycles():
    graph = {}
    for path in MODULES:
        me, imports = imports_of(path)
        graph[me] = {t for t, _, top in imports if top and t != me and not me.startswith(t + ".")
                     and t != "trimopt"}
        # deferred targets are edges too: a cycle through them is a cycle once both are imported
        graph[me] |= {m for m, _, _ in deferred_targets(path.read_text(encoding="utf-8")) if m != me}
    state: dict = {}
    cycles = []

    def dfs(node, stack):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt not in graph:
                continue
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                dfs(nxt, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            dfs(node, [])
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)
