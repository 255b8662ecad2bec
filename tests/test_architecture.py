"""The house's rules, read from the source: the imports of the project's own packages.

Every ``import`` and ``from ... import`` of ``mintime``, ``vehicle``, ``ocp`` and ``tracks`` is
read with :mod:`ast`, at module level and inside functions alike (an import in a function that
dodges a circle is still a circle).  The rules: no import circle between modules; a module of one
job of ``mintime/`` (``events``, ``logs``, ``fit``, ``studies``) takes only public names from
another job; nothing imports the command line; ``ocp`` never imports ``vehicle``, ``tracks`` or
``mintime``, and ``vehicle``, ``tracks`` never import ``mintime``; the leaf ``ocp.errors``, the
exceptions every layer raises, imports nothing of the project.
Each checking function is also run on a small graph that breaks its rule.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("mintime", "vehicle", "ocp", "tracks")
JOBS = ("events", "logs", "fit", "studies")
LEAF = "ocp.errors"    # the shared exceptions: importable from every layer


def module_name(path: Path) -> str:
    """``mintime/fit/correlate.py`` -> ``mintime.fit.correlate`` (a package: its ``__init__``)."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    """Every module of the project's packages, by dotted name."""
    return {module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))
            if ".venv" not in p.parts}


def imports_of(path: Path, modules: set[str]) -> list[tuple[str, str]]:
    """``(module, name)`` for every import of a project module in the file, wherever it stands;
    ``name`` is the imported name ('' for ``import a.b`` and for a module imported by name)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(a.name, "") for a in node.names if a.name in modules]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module in modules:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                found.append((sub, "") if sub in modules else (node.module, a.name))
    return found


def import_graph() -> dict[str, dict[str, set[str]]]:
    """module -> imported module -> the names taken from it."""
    modules = project_modules()
    graph: dict[str, dict[str, set[str]]] = {m: {} for m in modules}
    for name, path in modules.items():
        for target, imported in imports_of(path, set(modules)):
            if target != name:
                graph[name].setdefault(target, set()).update({imported} - {""})
    return graph


def circles(graph: dict[str, dict[str, set[str]]]) -> list[list[str]]:
    """The import circles: strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def job(module: str) -> str | None:
    """The job sub-package of a ``mintime`` module (``mintime.fit.correlate`` -> ``fit``)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 2 and parts[0] == "mintime" and parts[1] in JOBS else None


def private_across_jobs(graph: dict[str, dict[str, set[str]]]) -> list[str]:
    """``a -> b: _name`` where a module of one job takes a private name of another job's."""
    return [f"{a} -> {b}: {n}" for a, targets in graph.items() for b, names in targets.items()
            if job(a) and job(b) and job(a) != job(b)
            for n in sorted(names | {b.rsplit(".", 1)[-1]}) if n.startswith("_")]


def upward(graph: dict[str, dict[str, set[str]]]) -> list[str]:
    """Imports against the layers: of the command line; by ``ocp`` of ``vehicle``, ``tracks``
    or ``mintime``; by ``vehicle`` or ``tracks`` of ``mintime``; by the leaf of anything."""
    forbidden = {"ocp": ("vehicle", "tracks", "mintime"), "vehicle": ("mintime",),
                 "tracks": ("mintime",)}
    bad = []
    for a, targets in graph.items():
        top = a.split(".")[0]
        for b in targets:
            if b == "mintime.cli" or a == LEAF or \
                    (b != LEAF and b.split(".")[0] in forbidden.get(top, ())):
                bad.append(f"{a} -> {b}")
    return bad


# ---------------------------------------------------------------------------- the house
def test_the_graph_is_read():
    graph = import_graph()
    assert "mintime.fit.correlate" in graph and "vehicle.model" in graph
    assert "vehicle.declarations" in graph["vehicle.aero"]
    assert "mintime.cli" not in {b for targets in graph.values() for b in targets}


def test_no_import_circle():
    assert circles(import_graph()) == []


def test_jobs_take_only_public_names_of_each_other():
    assert private_across_jobs(import_graph()) == []


def test_imports_run_down_the_layers():
    assert upward(import_graph()) == []


# ------------------------------------------------------------------- the checks can fail
def test_a_circle_is_found_also_through_a_function_level_import(tmp_path):
    (tmp_path / "a.py").write_text("import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from c import g\n    return g\n")
    (tmp_path / "c.py").write_text("from a import x\n")
    (tmp_path / "d.py").write_text("import a\n")
    modules = {"a", "b", "c", "d"}
    graph = {m: {t: set() for t, _ in imports_of(tmp_path / f"{m}.py", modules)} for m in modules}
    assert circles(graph) == [["a", "b", "c"]]
    assert circles({"a": {"b": set()}, "b": {}}) == []


def test_a_private_name_of_another_job_is_found():
    graph = {"mintime.fit.report": {"mintime.fit.correlate": {"_operating"},
                                    "mintime.events.run": {"_guess", "run"}},
             "mintime.events.run": {}, "mintime.fit.correlate": {}}
    assert private_across_jobs(graph) == ["mintime.fit.report -> mintime.events.run: _guess"]


def test_an_upward_import_is_found():
    graph = {"ocp.model": {"vehicle.context": set(), "ocp.errors": set()},
             "vehicle.model": {"mintime.fit.correlate": set()},
             "mintime.studies.sweep": {"mintime.cli": set()},
             "ocp.errors": {}}
    assert upward(graph) == ["ocp.model -> vehicle.context",
                             "vehicle.model -> mintime.fit.correlate",
                             "mintime.studies.sweep -> mintime.cli"]
