"""The package's import graph has no circle and no import that runs back up its floors (issue 25).

Floors, lowest first: what a module may import is its own floor and those below. Function-level
(lazy) imports count too: a lazy import that climbs is still a climb.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
FLOORS = [  # (floor, module prefixes); the longest matching prefix decides a module's floor
    (0, ["doduo.conventions", "doduo.atomic", "doduo.precision", "doduo.lookahead", "doduo.io", "doduo.camera"]),
    (1, ["doduo.models", "doduo.weights", "doduo.registry", "doduo.backbones"]),
    (2, ["doduo.results", "doduo.checks", "doduo.confidence", "doduo.refine", "doduo.rotations", "doduo.sizing"]),
    (3, ["doduo.interface"]),
    (4, ["doduo.model", "doduo.baselines"]),
    (5, ["doduo.pretrained"]),
    (6, ["doduo.hub"]),
    (7, ["doduo.loading", "doduo"]),
    (8, ["doduo.track", "doduo.articulation", "doduo.manipulation", "doduo.viewer", "doduo.sim", "doduo.eval",
         "doduo.train", "doduo.pair_outputs", "doduo.viz", "doduo.deploy", "doduo.distributed"]),
    (9, ["doduo.cli", "doduo.__main__"]),
]


def modules() -> dict[str, Path]:
    out = {}
    for p in (SRC / "doduo").rglob("*.py"):
        name = ".".join(p.relative_to(SRC).with_suffix("").parts)
        out[name[: -len(".__init__")] if name.endswith(".__init__") else name] = p
    return out


def imports(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (anywhere in the file, resolved to the deepest module)."""
    graph = {}
    for name, path in mods.items():
        pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1] if node.level else []
                target = ".".join(base + ([node.module] if node.module else [])) if node.level else (node.module or "")
                for alias in node.names:
                    deps.add(f"{target}.{alias.name}" if f"{target}.{alias.name}" in mods else target)
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        graph[name] = {d for d in deps if d in mods and d != name}
    return graph


def floor(name: str) -> int:
    best = max(((len(p), f) for f, prefixes in FLOORS for p in prefixes if name == p or name.startswith(p + ".")), default=None)
    if best is None:
        raise AssertionError(f"{name} has no floor: add it to FLOORS in {Path(__file__).name}")
    return best[1]


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return imports(modules())


def test_no_import_runs_back_up(graph):
    climbs = [f"{m} (floor {floor(m)}) imports {d} (floor {floor(d)})" for m, deps in sorted(graph.items())
              for d in sorted(deps) if floor(d) > floor(m)]
    assert not climbs, "\n".join(climbs)


def circles(graph: dict[str, set[str]]) -> list[str]:
    """Every import circle a depth-first walk meets, as ``a -> b -> a``."""
    seen: dict[str, int] = {}  # 1: on the current path, 2: done
    found = []

    def visit(m: str, path: list[str]) -> None:
        seen[m] = 1
        for d in sorted(graph.get(m, ())):
            if seen.get(d) == 1:
                found.append(" -> ".join(path[path.index(d):] + [d]))
            elif d not in seen:
                visit(d, path + [d])
        seen[m] = 2

    for m in sorted(graph):
        if m not in seen:
            visit(m, [m])
    return found


def test_no_import_circle(graph):
    assert not circles(graph), "\n".join(circles(graph))


def test_the_check_sees_a_climb_and_a_circle():
    """The checker itself: a made-up graph with one climb and one circle is caught."""
    fake = {"doduo.interface": {"doduo.loading"}, "doduo.loading": {"doduo.interface"}}
    assert [d for m, ds in fake.items() for d in ds if floor(d) > floor(m)] == ["doduo.loading"]
    assert circles(fake) == ["doduo.interface -> doduo.loading -> doduo.interface"]
    assert floor("doduo.models.doduo_net") == 1 and floor("doduo.cli.match_cmd") == 9 and floor("doduo.model") == 4
