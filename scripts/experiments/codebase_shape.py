"""The shape of the codebase, as a newcomer meets it: the longest functions, the presets' size, the
documents' length, formatter opt-outs and long lines, and (where the ``duplicates`` tool is on the PATH)
how many pairs of places repeat six or more lines. Writes one JSON.

    .venv/bin/python scripts/experiments/codebase_shape.py --out docs/benchmarks/codebase_shape.json
    .venv/bin/python scripts/experiments/codebase_shape.py --root /tmp/old --label fe37a89 --out old.json

A function's length runs from its first decorator (or ``def``) to the end of its body, as the file
is formatted; the code folders are the library, the branches, scripts, benchmarks and examples.
"""

from __future__ import annotations

import argparse
import ast
import json
import shutil
import subprocess
from pathlib import Path

CODE = ("amplify_wm", "policy", "video_diffusion", "scripts", "benchmarks", "examples")


def function_lengths(root: Path, folders=CODE) -> list[tuple[int, str]]:
    """(lines, "path:line name") of every function and method under ``folders``, longest first."""
    rows = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    start = min([d.lineno for d in node.decorator_list] + [node.lineno])
                    rows.append((node.end_lineno - start + 1, f"{path.relative_to(root)}:{node.lineno} {node.name}"))
    return sorted(rows, reverse=True)


def text_lines(paths) -> int:
    return sum(len(p.read_text().splitlines()) for p in paths)


def python_files(root: Path) -> list[Path]:
    return [p for folder in (*CODE, "tests") for p in sorted((root / folder).rglob("*.py"))]


def duplicate_pairs(root: Path) -> str | None:
    """The first line of ``duplicates`` (pairs of places sharing 6+ lines), or None without the tool."""
    if shutil.which("duplicates") is None:
        return None
    out = subprocess.run(["duplicates", "--seconds", "120"], cwd=root, capture_output=True, text=True, check=False)
    return out.stdout.splitlines()[0] if out.stdout else None


def shape(root: Path) -> dict:
    functions = function_lengths(root)
    presets = sorted((root / "configs").rglob("*.yaml"))
    code = python_files(root)
    lines = [line for p in code for line in p.read_text().splitlines()]
    docs = {name: root / name for name in ("README.md", "docs/GUIDE.md", "docs/RESULTS.md", "docs/REFERENCE.md")}
    return {
        "longest_functions": [{"lines": n, "where": w} for n, w in functions[:5]],
        "functions_over_60_lines": sum(n > 60 for n, _ in functions),
        "preset_files": len(presets),
        "preset_lines": text_lines(presets),
        "document_lines": {name: text_lines([p]) for name, p in docs.items() if p.is_file()},
        "fmt_skip_markers": sum(line.rstrip().endswith("# fmt: skip") for line in lines),
        "python_lines_over_120": sum(len(line) > 120 for line in lines),
        "duplicates": duplicate_pairs(root),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[2])
    parser.add_argument("--label", default="this checkout", help="what the root is (e.g. a commit)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    result = {"label": args.label, **shape(args.root)}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
