"""The layer rule of the package, and a checker that reads the import graph from source.

Every module belongs to a layer; a module may import the modules of its own
subpackage (without cycles) and those of lower layers, never a higher layer or a
sibling subpackage of the same rank.  Imports are read with :mod:`ast` from the source
files, function-level (lazy) imports included, so the rule holds for whatever a
command may import late, not only for what loads at start.
"""

import ast
import dataclasses
import graphlib
from pathlib import Path

# Rank of each layer, lowest first.  The base modules of wdpr_hil (the package itself,
# errors, defaults, files, json_values) are rank 0: every layer may use them.
LAYER_RANKS = {
    "wdpr_hil": 0,
    "wdpr_hil.model": 1,
    "wdpr_hil.config": 2,
    "wdpr_hil.design": 3, "wdpr_hil.can": 3, "wdpr_hil.log": 3, "wdpr_hil.testing": 3,
    "drake_systems": 4,
    "wdpr_hil.runs": 5,
    "wdpr_hil.report": 6,
    "wdpr_hil.cli": 7,
}
PACKAGES = ("wdpr_hil", "drake_systems")


@dataclasses.dataclass(frozen=True)
class ImportEdge:
    """One import found in the source: ``importer`` imports ``imported`` at ``line``."""

    importer: str
    imported: str
    path: str
    line: int


def module_names(root):
    """Module name -> source file of every module of :data:`PACKAGES` under ``root``."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((Path(root) / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _resolve(name, modules):
    """The longest prefix of dotted ``name`` that is one of ``modules`` (None: not ours)."""
    parts = name.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in modules:
            return candidate
    return None


def import_edges(root):
    """Every import between modules of :data:`PACKAGES` under ``root``, lazy ones included.

    Returns
    -------
    (dict, list of ImportEdge)
        The modules (name -> path) and the edges.
    """
    modules = module_names(root)
    edges = []
    for importer, path in modules.items():
        package = importer if path.name == "__init__.py" else importer.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # relative import: from the importer's package upwards
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                # ``from pkg import mod`` imports the module pkg.mod where there is one
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules
                           else base for alias in node.names]
            for target in targets:
                imported = _resolve(target, modules)
                if imported is not None and imported != importer:
                    edges.append(ImportEdge(importer, imported, str(path), node.lineno))
    return modules, edges


def layer_of(module):
    """(layer name, rank) of a module: the longest prefix in :data:`LAYER_RANKS`."""
    layer = _resolve(module, LAYER_RANKS)
    if layer is None:
        raise ValueError(f"module {module} is in no layer of LAYER_RANKS")
    return layer, LAYER_RANKS[layer]


def layer_violations(edges):
    """The edges that import a higher layer or a sibling layer of the same rank.

    Returns
    -------
    list of str
        One line per violation: ``path:line: a imports b (layer x above layer y)``.
    """
    problems = []
    for e in edges:
        (a_layer, a_rank), (b_layer, b_rank) = layer_of(e.importer), layer_of(e.imported)
        if a_layer == b_layer:
            continue
        if b_rank >= a_rank:
            how = "above" if b_rank > a_rank else "beside"
            problems.append(f"{e.path}:{e.line}: {e.importer} imports {e.imported} "
                            f"(layer {b_layer} is {how} layer {a_layer})")
    return problems


def import_cycle(modules, edges):
    """A cycle of module imports, or None.

    Returns
    -------
    list of str or None
        The modules of one cycle, first repeated at the end (``a -> b -> a``).
    """
    graph = {m: set() for m in modules}
    for e in edges:
        graph[e.importer].add(e.imported)
    try:
        tuple(graphlib.TopologicalSorter(graph).static_order())
    except graphlib.CycleError as err:
        return list(reversed(err.args[1]))
    return None


def check_import_layers(root):
    """Every problem of the import graph under ``root``: layer violations and a cycle.

    Returns
    -------
    list of str
        Empty when the layering holds.
    """
    modules, edges = import_edges(root)
    problems = layer_violations(edges)
    cycle = import_cycle(modules, edges)
    if cycle:
        problems.append("import cycle: " + " -> ".join(cycle))
    return problems
