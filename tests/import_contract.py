"""The package's import contract, checked on the source tree with :mod:`ast` (no import is run).

Rules (ARCHITECTURE.md):

1. Layers: a module imports only modules of its own layer package or of lower layers
   (:data:`LAYERS`, bottom first). Packages on one layer (``report`` and ``export``) do not
   import each other. Nothing but ``toughcal.cli`` imports ``toughcal.cli``.
2. No import cycle between modules, function-local imports included.
3. No private name (``_name``) imported from another package, and no private module
   (``pkg._module``) imported from outside its package.
4. Function-local imports only for the optional or heavy dependencies of :data:`LOCAL_IMPORTS`,
   each with a comment on its line or the line above.
5. No module imports the package root ``toughcal`` (the public API in ``toughcal/__init__.py``
   sits above everything; the version lives in ``toughcal._version``).
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

#: Bottom first. A name is a module or a package (all its modules).
LAYERS: tuple[tuple[str, ...], ...] = (
    ("toughcal._version", "toughcal.validation"),
    ("toughcal._io", "toughcal._runtime"),
    ("toughcal.materials",),
    ("toughcal.cases",),
    ("toughcal.reference",),
    ("toughcal.mesh",),
    ("toughcal.elasticity",),
    ("toughcal.lefm",),
    ("toughcal.strength",),
    ("toughcal.growth",),
    ("toughcal.calibration",),
    ("toughcal.report", "toughcal.export"),
    ("toughcal.study",),
    ("toughcal.cli",),
    ("toughcal.__main__",),
)

#: Modules that may be imported inside a function: optional or heavy dependencies only.
LOCAL_IMPORTS = (
    "numba",
    "triangle",
    "gmsh",
    "skfem",
    "distributed",
    "pyarrow",
    "matplotlib",  # core, but 0.4 s of import: loaded with the first figure or polygon test
    "scipy.interpolate",  # core, but 0.1 s of import: loaded with the first spline (reference)
    "meshio",  # core, but 0.04 s of import: loaded to read a mesh file or write a VTU
    "scipy.optimize",  # core, but 0.07 s of start and exit: loaded by the fluid runs' root find
)


@dataclass(frozen=True)
class Import:
    importer: str
    target: str
    names: tuple[str, ...]
    line: int
    local: bool
    commented: bool


def module_name(path: Path, source_root: Path) -> str:
    parts = list(path.relative_to(source_root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _targets(node, module: str, is_package: bool, known: set[str]):
    """(target module, imported names) of one import statement."""
    if isinstance(node, ast.Import):
        return [(alias.name, ()) for alias in node.names]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        source = ".".join(base + ([node.module] if node.module else []))
    else:
        source = node.module or ""
    out = []
    plain = []
    for alias in node.names:
        sub = f"{source}.{alias.name}"
        if sub in known:  # ``from pkg import module``
            out.append((sub, ()))
        else:
            plain.append(alias.name)
    if plain:
        out.append((source, tuple(plain)))
    return out


def collect_imports(source_root: Path, package: str = "toughcal") -> tuple[set[str], list[Import]]:
    files = sorted((source_root / package).rglob("*.py"))
    known = {module_name(path, source_root) for path in files}
    imports: list[Import] = []
    for path in files:
        module = module_name(path, source_root)
        text = path.read_text()
        lines = text.splitlines()
        tree = ast.parse(text)
        local_nodes = set()
        for function in ast.walk(tree):
            if isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef):
                for node in ast.walk(function):
                    if isinstance(node, ast.Import | ast.ImportFrom):
                        local_nodes.add(id(node))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            if isinstance(node, ast.ImportFrom) and node.module == "__future__":
                continue
            line = lines[node.lineno - 1]
            above = lines[node.lineno - 2].strip() if node.lineno > 1 else ""
            commented = "#" in line or above.startswith("#")
            for target, names in _targets(node, module, path.name == "__init__.py", known):
                imports.append(
                    Import(module, target, names, node.lineno, id(node) in local_nodes, commented)
                )
    return known, imports


def _layer_of(module: str) -> tuple[int, str] | None:
    for index, layer in enumerate(LAYERS):
        for name in layer:
            if module == name or module.startswith(name + "."):
                return index, name
    return None


def _package_of(module: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 else module


def _cycles(known: set[str], imports: list[Import]) -> list[list[str]]:
    graph: dict[str, set[str]] = {module: set() for module in known}
    for item in imports:
        if item.target in known and item.target != item.importer:
            graph[item.importer].add(item.target)
    # Tarjan's strongly connected components.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = [0]

    def visit(node: str) -> None:
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for successor in sorted(graph[node]):
            if successor not in index:
                visit(successor)
                low[node] = min(low[node], low[successor])
            elif successor in on_stack:
                low[node] = min(low[node], index[successor])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def violations(source_root: Path, package: str = "toughcal") -> list[str]:
    """Every broken rule, one line each, ``importer:line: message``."""
    known, imports = collect_imports(source_root, package)
    problems: list[str] = []
    for item in imports:
        where = f"{item.importer}:{item.line}"
        internal = item.target == package or item.target.startswith(package + ".")
        if item.local and not any(
            item.target == name or item.target.startswith(name + ".") for name in LOCAL_IMPORTS
        ):
            problems.append(f"{where}: function-local import of {item.target}")
        elif item.local and not item.commented:
            problems.append(f"{where}: function-local import of {item.target} needs a comment")
        if not internal:
            continue
        if item.target == package and item.importer != package:
            problems.append(f"{where}: imports the package root {package}")
            continue
        if item.importer == package or item.target == package:
            continue  # the public API sits above every layer
        source_layer = _layer_of(item.importer)
        target_layer = _layer_of(item.target)
        if source_layer is None:
            problems.append(f"{where}: module {item.importer} is in no layer")
            continue
        if target_layer is None:
            problems.append(f"{where}: {item.target} is in no layer")
            continue
        if target_layer[0] > source_layer[0]:
            problems.append(
                f"{where}: {item.importer} (layer {source_layer[1]}) imports {item.target} "
                f"from the higher layer {target_layer[1]}"
            )
        elif target_layer[0] == source_layer[0] and target_layer[1] != source_layer[1]:
            problems.append(f"{where}: {item.importer} imports its sibling layer {target_layer[1]}")
        importer_package = _package_of(item.importer)
        target_package = _package_of(item.target)
        private_module = any(
            part.startswith("_") and part != "__init__" for part in item.target.split(".")[2:]
        )
        if private_module and importer_package != target_package:
            problems.append(f"{where}: imports the private module {item.target}")
        for name in item.names:
            if (
                name.startswith("_")
                and not name.startswith("__")
                and importer_package != target_package
            ):
                problems.append(f"{where}: imports the private name {item.target}.{name}")
    for component in _cycles(known, imports):
        problems.append("import cycle: " + " -> ".join(component))
    return problems
