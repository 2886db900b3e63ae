"""The layers hold: an AST walk over every module of the five packages checks who imports whom.

Every ``import`` counts, at module level and inside functions (lazy imports), as do
``importlib.import_module("...")`` calls with a literal name.  "Imports X" means directly, or
through a chain of module-level imports of other project modules (what loading the module
really loads); each failure names the chain.  The layers (README, docs/ARCHITECTURE.md):

* ``core`` is the bottom layer: it imports nothing of the project;
* ``links`` imports ``core`` only; it is the only package that imports pymavlink;
* ``sitl_plant`` imports neither ``fnn`` nor ``gcs``;
* the ground side of ``gcs`` (``gcs/ground/``, or while it is being moved there: station,
  estimator, trajectory, mission) never imports ``sitl_plant``;
* the run-time controllers of ``fnn`` import no ``sitl_plant``;
* no two modules import each other, directly or round a longer cycle; a lazy import counts
  (deferring an import into a function hides a cycle, it does not remove it); an
  ``if TYPE_CHECKING:`` import never runs and does not.
"""

from __future__ import annotations

import ast
from collections import deque
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("core", "links", "sitl_plant", "fnn", "gcs")
GROUND_MODULES = ("station", "estimator", "trajectory", "mission")
FNN_RUNTIME = ("flight", "hierarchy", "pid", "mixer", "adaptation")


@dataclass(frozen=True)
class Import:
    target: str  # the imported module, dotted (a project module resolved to its file's module)
    line: int
    module_level: bool  # runs when the module is loaded (not in a function or TYPE_CHECKING)
    typing_only: bool = False  # under ``if TYPE_CHECKING:``: never runs


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _project_files() -> dict[str, Path]:
    files = {}
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            files[_module_name(path)] = path
    return files


MODULES = _project_files()


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING"
            or isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _resolve(name: str) -> str:
    """A dotted name -> the longest prefix that is a project module, else the name itself."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        cand = ".".join(parts[:n])
        if cand in MODULES:
            return cand
    return name


def _imports_in(text: str, module: str, is_package: bool = False) -> list[Import]:
    """The imports of ``module``'s source ``text`` (``is_package``: an ``__init__.py``)."""
    tree = ast.parse(text)
    package = module if is_package else module.rpartition(".")[0]
    found: list[Import] = []

    def visit(node: ast.AST, module_level: bool, typing_only: bool) -> None:
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append(Import(_resolve(alias.name), node.lineno, module_level, typing_only))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                base_name = ".".join(base + ([node.module] if node.module else []))
            else:
                base_name = node.module or ""
            for alias in node.names:  # `from gcs.cli import fly` imports the module gcs.cli.fly
                full = f"{base_name}.{alias.name}"
                found.append(Import(_resolve(full if full in MODULES else base_name),
                                    node.lineno, module_level, typing_only))
        elif (isinstance(node, ast.Call) and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)
              and (isinstance(node.func, ast.Attribute) and node.func.attr == "import_module"
                   or isinstance(node.func, ast.Name)
                   and node.func.id in ("import_module", "__import__"))):
            found.append(Import(_resolve(node.args[0].value), node.lineno, False, typing_only))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            module_level = False
        for child in ast.iter_child_nodes(node):
            typing = (isinstance(node, ast.If) and _is_type_checking(node.test)
                      and child in node.body)
            visit(child, module_level and not typing, typing_only or typing)

    visit(tree, True, False)
    return list(dict.fromkeys(found))  # `from m import a, b` is one import of m


def _imports_of(module: str) -> list[Import]:
    path = MODULES[module]
    return _imports_in(path.read_text(encoding="utf-8"), module, path.name == "__init__.py")


IMPORTS = {m: _imports_of(m) for m in MODULES}


def _package(name: str) -> str:
    return name.split(".")[0]


def _loaded_imports(module: str, stop: tuple[str, ...] = ()) -> dict[str, list[str]]:
    """Every project module that loading ``module`` loads, with the (shortest) chain that loads
    it; the walk does not go on through the modules of the ``stop`` packages."""
    chains = {module: [module]}
    queue = deque([module])
    while queue:
        m = queue.popleft()
        if m != module and _package(m) in stop:
            continue
        for imp in IMPORTS[m]:
            if imp.module_level and imp.target in MODULES and imp.target not in chains:
                chains[imp.target] = chains[m] + [imp.target]
                queue.append(imp.target)
    return chains


def violations(modules, forbidden: tuple[str, ...]) -> list[str]:
    """``file:line: imports X`` for each direct import (lazy too) of a ``forbidden`` package,
    and ``module: loads X through a -> b -> X`` for each one reached by module-level chains."""
    out = []
    for m in sorted(modules):
        for imp in IMPORTS[m]:
            if _package(imp.target) in forbidden:
                where = "" if imp.module_level else " (inside a function)"
                out.append(f"{MODULES[m].relative_to(REPO)}:{imp.line}: imports {imp.target}"
                           f"{where}")
        for target, chain in _loaded_imports(m, stop=forbidden).items():
            if _package(target) in forbidden and len(chain) > 2:
                out.append(f"{m}: loads {target} through {' -> '.join(chain)}")
    return out


def _in_package(pkg: str) -> list[str]:
    return [m for m in MODULES if _package(m) == pkg]


def ground_side() -> list[str]:
    """``gcs.ground`` and every module in it (the four named ones must be there)."""
    return [m for m in MODULES if m == "gcs.ground" or m.startswith("gcs.ground.")]


def fnn_runtime() -> list[str]:
    return [f"fnn.{name}" for name in FNN_RUNTIME]


# ---- the walk itself sees what it must ------------------------------------------------------

def test_that_the_walk_finds_every_package_and_the_named_modules():
    for pkg in PACKAGES:
        assert pkg in MODULES, f"{pkg}/__init__.py not found"
        assert len(_in_package(pkg)) > 1
    for m in [f"gcs.ground.{name}" for name in GROUND_MODULES] + fnn_runtime():
        assert m in MODULES, f"{m}: no such module"


def test_that_the_walk_sees_module_level_lazy_and_relative_imports():
    # references the walk must reproduce: the codec's pymavlink import, the CLI's commands,
    # and a lazy import inside a function (``gcs demo`` loads gcs.studies.demo when it runs)
    codec = {(i.target, i.module_level) for i in IMPORTS["links.mavlink"]}
    assert any(t.startswith("pymavlink") and level for t, level in codec)
    cli = {(i.target, i.module_level) for i in IMPORTS["gcs.cli"]}
    assert ("gcs.cli.fly", True) in cli
    demo = {(i.target, i.module_level) for i in IMPORTS["gcs.cli.demo"]}
    assert ("gcs.studies.demo", False) in demo
    # relative imports, on a module a.x.m (with modules a.x.b, a.x.c and a.e)
    saved = dict(MODULES)
    try:
        MODULES.update(dict.fromkeys(("a.x.m", "a.x.b", "a.x.c", "a.e"), REPO))
        text = "from . import b\nfrom .c import d\ndef f():\n    from ..e import g\n"
        assert {(i.target, i.module_level) for i in _imports_in(text, "a.x.m")} == {
            ("a.x.b", True), ("a.x.c", True), ("a.e", False)}
        text = "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from a.e import g\n"
        assert Import("a.e", 3, False, True) in _imports_in(text, "a.x.m")
    finally:
        MODULES.clear()
        MODULES.update(saved)


# ---- the contracts -------------------------------------------------------------------------

def _assert_none(found: list[str]) -> None:
    assert not found, "\n" + "\n".join(found)


def test_that_core_imports_nothing_of_the_project():
    _assert_none(violations(_in_package("core"), ("links", "sitl_plant", "fnn", "gcs")))


def test_that_links_imports_no_other_project_package_than_core():
    _assert_none(violations(_in_package("links"), ("sitl_plant", "fnn", "gcs")))


def test_that_sitl_plant_imports_neither_fnn_nor_gcs():
    _assert_none(violations(_in_package("sitl_plant"), ("fnn", "gcs")))


def test_that_only_links_imports_pymavlink():
    outside = [m for m in MODULES if _package(m) != "links"]
    _assert_none([f"{MODULES[m].relative_to(REPO)}:{i.line}: imports {i.target}"
                  for m in sorted(outside) for i in IMPORTS[m]
                  if _package(i.target) == "pymavlink"])


def test_that_the_ground_side_never_imports_sitl_plant():
    _assert_none(violations(ground_side(), ("sitl_plant",)))


def test_that_the_fnn_run_time_controllers_import_no_sitl_plant():
    _assert_none(violations(fnn_runtime(), ("sitl_plant",)))


def test_that_loading_the_command_line_loads_no_extra():
    # torch, dask, mavsdk and scikit-fuzzy are extras (pyproject.toml): the modules `gcs`
    # loads before it runs a command may import them only inside the functions that need them
    extras = ("torch", "dask", "distributed", "mavsdk", "skfuzzy", "networkx")
    # the walk sees them where they are (fnn.anfis is the torch side of training)
    assert any(i.target == "torch" and i.module_level for i in IMPORTS["fnn.anfis"])
    _assert_none([f"{' -> '.join(chain)}: imports {imp.target} at line {imp.line}"
                  for m, chain in sorted(_loaded_imports("gcs.cli").items())
                  for imp in IMPORTS[m] if imp.module_level and _package(imp.target) in extras])


def import_cycles() -> list[list[str]]:
    """The strongly connected components (Tarjan) of more than one module of the graph of the
    imports between project modules that can run (lazy ones too); each sorted, sorted."""
    graph = {m: sorted({i.target for i in IMPORTS[m] if not i.typing_only
                        and i.target in MODULES and i.target != m}) for m in MODULES}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    sccs: list[list[str]] = []

    def strongconnect(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                sccs.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strongconnect(v)
    return sorted(sccs)


def test_that_the_cycle_finder_finds_a_known_cycle():
    saved = {m: IMPORTS[m] for m in ("links.clock", "links.frames")}
    try:  # a cycle added by hand between two modules that have none, one import of it lazy
        IMPORTS["links.clock"] = saved["links.clock"] + [Import("links.frames", 1, True)]
        IMPORTS["links.frames"] = saved["links.frames"] + [Import("links.clock", 9, False)]
        assert ["links.clock", "links.frames"] in import_cycles()
        IMPORTS["links.frames"] = saved["links.frames"] + [Import("links.clock", 9, False, True)]
        assert ["links.clock", "links.frames"] not in import_cycles()
    finally:
        IMPORTS.update(saved)


def test_that_no_modules_import_each_other():
    _assert_none([" <-> ".join(c) for c in import_cycles()])
