"""The package's import graph: one way, no cycles, no borrowed private names.

Every ``import`` statement of every module of ``sidlib`` is read (at module
level and inside functions alike, since a function-level import is still an
edge of the graph, only a hidden one), resolved to the sidlib module it
loads, and the graph is checked:

* it has no cycle (``graphlib`` finds one if there is);
* importing a submodule of another package counts as importing that
  package's ``__init__`` too, which is how Python runs it (this is the edge
  that hid ``compat -> estimation._newton -> estimation/__init__ -> _prep ->
  compat``);
* no module imports an underscore name from another sidlib module;
* imports inside functions are only the heavy optional ones, each with a
  comment saying why it is lazy (the command line also defers the stage it
  runs, so that it starts quickly).

``sidlib`` and ``sidlib.plotting`` resolve their submodules on first
attribute access (``__getattr__``), so importing the package runs none of
them: those loads are not edges of the graph.
"""

from __future__ import annotations

import ast
import graphlib
import pathlib

import pytest

import sidlib

PKG = pathlib.Path(sidlib.__file__).resolve().parent

#: Third-party packages heavy enough to import only when used (with a comment).
HEAVY = {"matplotlib", "papermill", "nbconvert", "nbformat", "jupyter_client", "dask",
         "distributed", "control", "tqdm", "pyarrow", "hypothesis",
         "threadpoolctl"}   # 25-40 ms (ctypes, library scan), for tdoe's REML only
#: scipy subpackages whose import is heavy, with why they may be loaded when used.
LAZY_SUBMODULES = {
    # its __init__ imports scipy.stats, scipy.interpolate and scipy.spatial: ~0.8 s,
    # more than the rest of ``sidlib estimate`` (issue 12)
    "scipy.signal",
    # ~0.2 s at import, for one moving-average filter
    "scipy.ndimage",
    # ~0.3 s at import; only the servo fit and the nonlinear trim use it, never
    # ``sidlib estimate`` (whose optimiser is sidlib.mle)
    "scipy.optimize",
    # ~0.3 s at import (it pulls in scipy.special); only the sine series and the
    # smoother use it, not the band transform of ``sidlib estimate`` (issue 12)
    "scipy.fft",
}
#: The command line may also defer core packages, so that it starts quickly.
CLI_DEFERRED = {"pandas", "numpy", "scipy"}


def _modules():
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        parts = list(rel.parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (path, is_pkg)
    return out


MODULES = _modules()


def _package_of(name):
    path, is_pkg = MODULES[name]
    return name if is_pkg else name.rpartition(".")[0]


def _resolve(module, node):
    """Sidlib modules loaded by an import statement, with the names it takes."""
    targets = []
    if isinstance(node, ast.Import):
        for a in node.names:
            if a.name == "sidlib" or a.name.startswith("sidlib."):
                targets.append((a.name, None))
        return targets
    if node.level:
        base = _package_of(module).split(".")
        base = base[:len(base) - (node.level - 1)]
        src = ".".join(base + ([node.module] if node.module else []))
    else:
        src = node.module or ""
        if not (src == "sidlib" or src.startswith("sidlib.")):
            return []
    for a in node.names:
        sub = f"{src}.{a.name}"
        if sub in MODULES:
            targets.append((sub, None))
        else:
            targets.append((src, a.name))
    return targets


def _imports():
    """(module, target module, imported name, lineno, inside a function) for every import."""
    rows = []
    for mod, (path, _) in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        parents = {}
        for parent in ast.walk(tree):
            for child in ast.iter_child_nodes(parent):
                parents[child] = parent
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            p, in_func = parents.get(node), False
            while p is not None:
                if isinstance(p, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    in_func = True
                    break
                p = parents.get(p)
            for target, name in _resolve(mod, node):
                rows.append((mod, target, name, node.lineno, in_func))
    return rows


IMPORTS = _imports()


def _graph():
    graph = {m: set() for m in MODULES}
    for mod, target, _, _, _ in IMPORTS:
        if target not in MODULES:
            continue
        graph[mod].add(target)
        # importing a.b.c runs a/__init__ and a/b/__init__ first, unless we are inside them
        parts = target.split(".")
        for i in range(1, len(parts)):
            pkg = ".".join(parts[:i])
            if pkg in MODULES and not (mod == pkg or mod.startswith(pkg + ".")):
                graph[mod].add(pkg)
    for m in graph:
        graph[m].discard(m)
    return graph


def test_every_import_resolves_to_a_sidlib_module():
    missing = sorted({(m, t) for m, t, *_ in IMPORTS if t not in MODULES})
    assert not missing, f"imports of modules that do not exist: {missing}"


def test_the_import_graph_has_no_cycle():
    try:
        graphlib.TopologicalSorter(_graph()).prepare()
    except graphlib.CycleError as exc:
        pytest.fail("import cycle: " + " -> ".join(exc.args[1]))


def test_the_checker_finds_a_cycle():
    # the test above can fail: a two-module loop is reported
    with pytest.raises(graphlib.CycleError):
        graphlib.TopologicalSorter({"a": {"b"}, "b": {"a"}}).prepare()


def test_no_module_imports_another_modules_private_names():
    bad = [f"{m}:{line} imports {name} from {t}" for m, t, name, line, _ in IMPORTS
           if name and name.startswith("_") and not name.startswith("__") and t != m]
    assert not bad, "\n".join(bad)


def _lazy_third_party():
    rows = []
    for mod, (path, _) in MODULES.items():
        lines = path.read_text(encoding="utf-8").splitlines()
        tree = ast.parse("\n".join(lines))
        for func in ast.walk(tree):
            if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in ast.walk(func):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level:
                    names = [node.module or ""]
                else:
                    continue
                for n in names:
                    if n.split(".")[0] == "sidlib":
                        continue
                    here = lines[node.lineno - 1]
                    above = lines[node.lineno - 2] if node.lineno > 1 else ""
                    commented = "#" in here or above.strip().startswith("#")
                    rows.append((mod, node.lineno, n, commented))
    return rows


def test_function_level_imports_are_heavy_optional_ones_with_a_reason():
    bad = [f"{m}:{line} imports {n} inside a function"
           + ("" if n.split(".")[0] in HEAVY else " (not a heavy optional package)")
           + ("" if ok else " without a comment saying why")
           for m, line, n, ok in _lazy_third_party()
           if (n.split(".")[0] not in HEAVY and n not in LAZY_SUBMODULES
               and not (m == "sidlib.cli" and n.split(".")[0] in CLI_DEFERRED)) or not ok]
    assert not bad, "\n".join(bad)


def test_function_level_sidlib_imports_only_defer_heavy_stages():
    # the library proper imports sidlib at the top; only the command line (which
    # loads just the stage it runs) and the plotting hooks of result objects
    # (matplotlib) defer them
    bad = [f"{m}:{line} imports {t} inside a function" for m, t, _, line, in_func in IMPORTS
           if in_func and m != "sidlib.cli" and not t.startswith("sidlib.plotting")]
    assert not bad, "\n".join(bad)
