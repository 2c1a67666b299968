"""The package's layout rules (docs/layout-python.md): no import cycle between `flag_avatar` modules, one
`DatasetError`, no module over 600 lines."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "export" / "flag_avatar"
MAX_LINES = 600


def modules() -> dict[str, tuple[Path, bool]]:
    """Dotted module name -> (file, whether it is a package's __init__)."""
    out: dict[str, tuple[Path, bool]] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if is_package else parts)] = (path, is_package)
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the flag_avatar modules it imports, at module level or inside functions alike.

    `import a.b` and `from a import b` (b a module) are edges to a.b; `from a.b import name` is an edge to
    a.b; relative imports are resolved against the importing module's package.
    """
    mods = modules()

    def known(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, (path, is_package) in mods.items():
        package = name if is_package else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    module = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    module = node.module or ""
                targets = [f"{module}.{a.name}" if f"{module}.{a.name}" in mods else module
                           for a in node.names]
            for target in targets:
                resolved = known(target) if target.startswith("flag_avatar") else None
                if resolved and resolved != name:
                    graph[name].add(resolved)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a path [a, b, ..., a], or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return None


def test_the_graph_sees_every_kind_of_import() -> None:
    graph = import_graph()
    assert len(graph) > 50
    assert "flag_avatar.body.kinematics" in graph["flag_avatar.body.model"]  # relative, module level
    assert "flag_avatar.body.skeleton" in graph["flag_avatar.model.config"]  # absolute
    assert "flag_avatar.data.leakage" in graph["flag_avatar.data.__main__"]  # inside a function


def test_no_import_cycle_between_modules() -> None:
    assert find_cycle(import_graph()) is None, " -> ".join(find_cycle(import_graph()) or [])


def test_find_cycle_finds_one() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


# The layers of docs/layout-python.md, bottom first: a module imports from its own folder and from rows
# below its own, never from above nor from another folder of its row.
LAYERS = (
    ("paths", "rotations"),
    ("fixtures",),
    ("body",),
    ("data",),
    ("device",),
    ("model", "hands"),
    ("train",),
    ("feet",),
    ("baselines", "onnx_export"),
    ("evaluate",),
    ("amass",),
)


def test_imports_only_go_down_the_layers() -> None:
    rank = {part: i for i, row in enumerate(LAYERS) for part in row}

    def part(module: str) -> str:
        return module.split(".")[1] if module.count(".") else module

    upward = [
        f"{m} -> {t}" for m, targets in import_graph().items() for t in targets
        if part(m) in rank and part(t) in rank and part(m) != part(t) and rank[part(m)] <= rank[part(t)]
    ]
    assert sorted(set(map(part, modules())) - {"flag_avatar"} - set(rank)) == []
    assert upward == []


def test_one_dataset_error() -> None:
    defs = [
        str(path.relative_to(PACKAGE))
        for path, _ in modules().values()
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.ClassDef) and node.name == "DatasetError"
    ]
    assert defs == ["data/dataset.py"]


def test_train_is_a_package() -> None:
    assert (PACKAGE / "train" / "__init__.py").is_file()
    assert (PACKAGE / "train" / "__main__.py").is_file()
    assert not (PACKAGE / "train.py").exists()


def test_no_module_over_600_lines() -> None:
    long = {str(p.relative_to(PACKAGE)): n for p, _ in modules().values()
            if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert long == {}
