"""The layers import downward: ``amplify_wm`` below the branches (``policy``, ``video_diffusion``),
the library below its commands, and no two modules importing each other, directly or round a
longer circle.

Every ``import`` / ``from ... import`` counts, also those inside functions (a lazy import is still a
dependency) and under ``TYPE_CHECKING``; relative imports are resolved against the importing module.
An import edge goes to the most specific module it names (``from amplify_wm import cli`` ->
``amplify_wm.cli``), not to the packages above it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("amplify_wm", "policy", "video_diffusion")
BRANCHES = ("policy", "video_diffusion")
MAY_REACH_BRANCHES = {"amplify_wm.cli"}  # the one place that wires the branches' commands in
# The commands: they parse a config and call the library; the library never imports them. A command
# may call another (the main job runs the stage commands).
COMMANDS = (
    "amplify_wm.cli",
    "amplify_wm.commands",
    "policy.commands",
    "policy.train",
    "policy.main_job",
    "policy.experiments",
    "video_diffusion.commands",
    "video_diffusion.train",
    "video_diffusion.generate",
    "video_diffusion.evaluate",
    "video_diffusion.main_job",
)


def is_command(module: str, commands: tuple[str, ...] = COMMANDS) -> bool:
    return any(module == c or module.startswith(c + ".") for c in commands)


def command_imports(graph: dict[str, set[str]], commands: tuple[str, ...] = COMMANDS) -> list[str]:
    """``module -> command`` for each library module that imports a command module."""
    return sorted(
        f"{m} -> {t}"
        for m, targets in graph.items()
        if not is_command(m, commands)
        for t in targets
        if is_command(t, commands)
    )


def _module_name(root: Path, path: Path) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path, packages: tuple[str, ...]) -> dict[str, set[str]]:
    """Module -> every module name it imports (resolved, absolute), for the modules of ``packages``."""
    files = {_module_name(root, p): p for pkg in packages for p in sorted((root / pkg).rglob("*.py"))}
    graph = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets |= {_most_specific(a.name, files) for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # from . import x, from ..y import z
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                for a in node.names:  # `from pkg import mod` imports the module pkg.mod
                    sub = f"{base}.{a.name}"
                    targets.add(sub if sub in files else _most_specific(base, files))
        graph[name] = targets - {name}
    return graph


def _most_specific(name: str, known) -> str:
    """``a.b.c`` -> the longest of ``a.b.c``, ``a.b``, ``a`` that is a known module (else ``name``)."""
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in known:
            return ".".join(parts[:i])
    return name


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module: each a set of modules that all
    reach each other through imports (sorted, for a readable message)."""

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for t in graph.get(todo.pop(), ()):
                if t in graph and t not in seen:
                    seen.add(t)
                    todo.append(t)
        return seen

    reaches = {m: reach(m) for m in graph}
    circles = {frozenset({m} | {o for o in reaches[m] if m in reaches[o]}) for m in graph if m in reaches[m]}
    return sorted(sorted(c) for c in circles if len(c) > 1)


def upward_imports(graph: dict[str, set[str]], lower: str, upper: tuple[str, ...], allowed=()) -> list[str]:
    """``module -> target`` for each import from the ``lower`` package into one of ``upper``."""
    return sorted(
        f"{m} -> {t}"
        for m, targets in graph.items()
        if m.split(".")[0] == lower and m not in allowed
        for t in targets
        if t.split(".")[0] in upper
    )


# ---------------------------------------------------------------------- the project
def test_no_import_circles():
    circles = import_circles(import_graph(ROOT, PACKAGES))
    assert not circles, (
        "import circles (a shared helper belongs in the lower module, or a small new one "
        "both import; or hand a callback down): " + "; ".join(" <-> ".join(c) for c in circles)
    )


def test_amplify_wm_imports_no_branch_except_the_cli():
    graph = import_graph(ROOT, PACKAGES)
    assert len([m for m in graph if m.startswith("amplify_wm.")]) > 20  # the walk really found the package
    upward = upward_imports(graph, "amplify_wm", BRANCHES, allowed=MAY_REACH_BRANCHES)
    assert not upward, f"amplify_wm sits below the branches, yet: {upward}"


def test_the_library_imports_no_command():
    graph = import_graph(ROOT, PACKAGES)
    assert sum(is_command(m) for m in graph) >= 8  # the command modules are there to be found
    found = command_imports(graph)
    assert not found, f"library modules import commands (move what they need into the library): {found}"


# ---------------------------------------------------------------------- the checks can fail
def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text(text)


def test_the_checks_find_a_circle_and_an_upward_import(tmp_path):
    _write(
        tmp_path,
        {
            "low/__init__.py": "",
            "low/a.py": "from low import b\n",  # a -> b at import time
            "low/b.py": "def f():\n    from . import a  # b -> a, lazily and relative\n",
            "low/c.py": "import low.a\nfrom .sub.d import x\n",  # c -> a, c -> sub.d: no circle
            "low/sub/__init__.py": "",
            "low/sub/d.py": "x = 1\ndef g():\n    from ..c import y  # d -> c: closes c -> d -> c\n",
            "low/e.py": "import top.mod\n",  # an upward import
            "top/__init__.py": "",
            "top/mod.py": "from low.a import *\n",
        },
    )
    graph = import_graph(tmp_path, ("low", "top"))
    assert graph["low.b"] == {"low.a"} and graph["low.sub.d"] == {"low.c"}
    assert import_circles(graph) == [["low.a", "low.b"], ["low.c", "low.sub.d"]]
    assert upward_imports(graph, "low", ("top",)) == ["low.e -> top.mod"]
    assert upward_imports(graph, "low", ("top",), allowed={"low.e"}) == []
    assert command_imports(graph, commands=("low.sub",)) == ["low.c -> low.sub.d"]
    assert command_imports(graph, commands=("low.a",)) == ["low.b -> low.a", "low.c -> low.a", "top.mod -> low.a"]
