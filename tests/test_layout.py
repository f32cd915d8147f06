"""The package's layering, read from the imports of every module (issue 10): subpackages in
data-flow order, lower never importing higher, the cross-cutting modules importing only each
other, nothing importing the CLI, and no import cycles."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "latentcgan"
#: The data flow, bottom to top; a module may import its own layer and those before it.
LAYERS = ("world", "learning", "planning", "motion", "recording", "experiments")
CROSS_CUTTING = {"config", "files", "errors", "hardware"}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every ``latentcgan.…`` module ``path`` imports, at module level or inside functions."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("latentcgan")}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.startswith("latentcgan"):
                found.add(mod)
                # `from latentcgan.x import y` may name a submodule y
                found |= {f"{mod}.{a.name}" for a in node.names}
    modules = {_module_name(p) for p in PACKAGE.rglob("*.py")}
    return {m for m in found if m in modules and m != name}


def _unit(module: str) -> str:
    """``latentcgan.world.scene`` -> ``world``; ``latentcgan.config`` -> ``config``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


GRAPH = {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}


def test_every_module_is_in_a_layer_or_cross_cutting():
    units = {_unit(m) for m in GRAPH}
    assert units <= set(LAYERS) | CROSS_CUTTING | {"cli", "__init__"}, units


def violations(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """The (importer, imported) pairs of ``graph`` that go against the layering."""
    bad = []
    for module, imports in graph.items():
        unit = _unit(module)
        for imp in imports:
            target = _unit(imp)
            if target == "cli":
                bad.append((module, imp))
            elif unit in CROSS_CUTTING and target not in CROSS_CUTTING:
                bad.append((module, imp))
            elif unit in LAYERS and target in LAYERS:
                if LAYERS.index(target) > LAYERS.index(unit):
                    bad.append((module, imp))
    return bad


def test_lower_layers_never_import_higher_ones():
    assert not violations(GRAPH), f"imports against the data flow: {violations(GRAPH)}"


def test_no_import_cycles():
    state: dict[str, int] = {}

    def visit(m: str, trail: list[str]) -> None:
        state[m] = 1
        for n in sorted(GRAPH.get(m, ())):
            if state.get(n) == 1:
                raise AssertionError("import cycle: " + " -> ".join(trail + [m, n]))
            if n not in state:
                visit(n, trail + [m])
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [])


def test_the_rule_sees_a_violation():
    """The checker itself catches each kind of wrong import, and the graph sees real edges."""
    fake = {
        "latentcgan.world.scene": {"latentcgan.experiments.report"},
        "latentcgan.files": {"latentcgan.world.scene"},
        "latentcgan.motion.solve": {"latentcgan.cli", "latentcgan.planning.repair"},
    }
    assert sorted(violations(fake)) == [
        ("latentcgan.files", "latentcgan.world.scene"),
        ("latentcgan.motion.solve", "latentcgan.cli"),
        ("latentcgan.world.scene", "latentcgan.experiments.report"),
    ]
    assert "latentcgan.world.scene" in GRAPH["latentcgan.planning.repair"]


def test_no_module_named_after_a_table():
    assert not [p for p in PACKAGE.rglob("*.py") if p.stem.startswith("table")]
