"""The documents hold together: every relative link in the README, docs/ and CHANGELOG points at a
file that exists (and, for a Markdown file, at a heading it has); the README stays short and keeps
the two set-up commands that `.ci/run` and a fresh user rely on; RESULTS opens with its headline
table; the README and GUIDE describe the present, not the history."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
DOCS = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def prose(text: str) -> str:
    """``text`` without its fenced code blocks (a link or "issue" there is code, not prose)."""
    return re.sub(r"^```.*?^```", "", text, flags=re.DOTALL | re.MULTILINE)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in prose(path.read_text()).splitlines():
        m = re.match(r"^#{1,6} (.*)", line)
        if m:
            s = slug(m.group(1))
            out.add(s if s not in seen else f"{s}-{seen[s]}")  # GitHub numbers repeated headings
            seen[s] = seen.get(s, 0) + 1
    return out


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_points_at_something_that_exists(doc):
    assert doc.is_file(), doc
    bad = []
    for target in LINK.findall(prose(doc.read_text())):
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        path = (doc.parent / file).resolve() if file else doc
        if not path.exists():
            bad.append(f"{target}: no such file")
        elif anchor and path.suffix == ".md" and anchor not in anchors(path):
            bad.append(f"{target}: no heading with that anchor in {path.name}")
    assert not bad, f"{doc.relative_to(ROOT)}: " + "; ".join(bad)


def test_the_readme_is_short_and_keeps_the_two_set_up_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 250
    # `.ci/run` runs the second one; a fresh user types both exactly as written.
    assert "```bash\nbash scripts/setup.sh && .venv/bin/amplify-wm run --config configs/main.yaml\n```" in text
    assert "```bash\nbash scripts/setup.sh libero lerobot && .venv/bin/python -m pytest\n```" in text
    assert "bash scripts/setup.sh libero lerobot && .venv/bin/python -m pytest" in (ROOT / ".ci" / "run").read_text()


def test_the_readme_video_example_names_the_main_jobs_own_runs():
    """The README's five lines of Python load what `amplify-wm run --config configs/main.yaml` writes."""
    import yaml

    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?VideoPipeline\.from_pretrained.*?)```", text, flags=re.DOTALL).group(1)
    assert len([line for line in code.splitlines() if line.strip()]) <= 5  # the formatter adds a blank line
    main = yaml.safe_load((ROOT / "configs" / "main.yaml").read_text())
    out = main.get("out_dir", "runs/main")
    for path in re.findall(r'"(runs/[^"]+)"', code):
        assert path.startswith(f"{out}/"), path
    for sub in ("video/motion", "forward", "cache"):
        assert f'"{out}/{sub}"' in code, sub


def test_results_open_with_the_headline_table_and_keep_the_premise_section():
    text = (ROOT / "docs" / "RESULTS.md").read_text()
    head = text.splitlines()[:20]
    assert "## Headline results" in head
    assert any(line.startswith("| claim |") for line in head)
    # Every headline row names a command and links to the section that holds it.
    table = text.split("## Headline results", 1)[1].split("\n\n", 2)[2].split("\n\n", 1)[0]
    rows = [r for r in table.splitlines() if r.startswith("| ") and not r.startswith("| claim")]
    assert len(rows) >= 10
    for row in rows:
        assert "`" in row.split("|")[3] and "](#" in row.split("|")[4], row
    topics = [m for m in re.findall(r"^## (.*)", prose(text), flags=re.MULTILINE)]
    assert topics[-1] == "Test suite"
    video = prose(text).split("\n## Video branch\n", 1)[1].split("\n## ", 1)[0]
    testbed = video.index("### The video testbed")
    premise = video.index("### AMPLIFY's premise on the video testbed: forward models trained on more video")
    assert testbed < premise and not re.search(r"^### ", video[testbed + 4 : premise], flags=re.MULTILINE)


@pytest.mark.parametrize("name", ["README.md", "docs/GUIDE.md"])
def test_the_readme_and_guide_describe_the_present_without_issue_numbers(name):
    text = prose((ROOT / name).read_text())
    assert not re.findall(r"\b[Ii]ssues? \d+", text), "history belongs in CHANGELOG.md"
