"""The headline numbers of README.md and docs/RESULTS.md, recomputed from their committed evidence
(docs/claims.yaml): a number changed by hand in a document, or a JSON that no longer says it, fails."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from amplify_wm.seeds import over_seeds, permutation_test

ROOT = Path(__file__).resolve().parents[1]
CLAIMS = yaml.safe_load((ROOT / "docs" / "claims.yaml").read_text())["claims"]
NUMBER = re.compile(r"[−+-]?\d+\.\d+|\d+(?= ?%)")  # decimals and percentages: the results a row states


def success(j: dict, method: str) -> list[float]:
    """Each run's mean success of one method (an experiment's JSON), in run order."""
    return [r["mean_success"] for r in j["runs"] if r["method"] == method]


def run(j: dict, name: str) -> float:
    (value,) = [r["mean_success"] for r in j["runs"] if r["name"] == name]
    return value


def pct(x: float, digits: int = 1) -> str:
    return f"{100 * x:.{digits}f}"


def signed(x: float, digits: int = 2) -> str:
    return f"{'+' if x >= 0 else '−'}{abs(x):.{digits}f}"  # the documents' minus sign is U+2212


def pm(d: dict, digits: int = 2) -> str:
    """``{"mean", "sem"}`` -> "+0.26 ± 0.08"."""
    return f"{signed(d['mean'], digits)} ± {d['sem']:.{digits}f}"


HELPERS = {
    "success": success,
    "run": run,
    "pct": pct,
    "signed": signed,
    "pm": pm,
    "mean": lambda v: over_seeds(v)["mean"],
    "sd": lambda v: over_seeds(v)["sd"],
    "permutation_test": permutation_test,
    "round": round,
    "float": float,
    "str": str,
    "max": max,
    "min": min,
    "sum": sum,
    "len": len,
    "all": all,
}


def headline_rows(doc: str) -> list[list[str]]:
    """The cells of every data row of a document's headline table (its first table)."""
    lines = (ROOT / doc).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| claim |"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip().strip("|").split("|")])
    return rows


def find(pattern: str, text: str) -> str:
    """The first group of ``pattern`` in a log (evidence that is a command's text output)."""
    match = re.search(pattern, text)
    assert match, f"no {pattern!r} in the log"
    return match.group(1)


HELPERS["find"] = find


def rendered(claim: dict) -> list[str]:
    raw = (ROOT / claim["json"]).read_text()
    j = raw if claim["json"].endswith(".log") else json.loads(raw)
    scope = {"__builtins__": {}, **HELPERS, "j": j}  # globals, so generator expressions see them too
    return [eval(n["expr"], scope) for n in claim["numbers"]]  # noqa: S307


def check(doc: str, rows: list[list[str]]) -> list[str]:
    """What does not hold: rows without a claim, claims' texts not in their row, numbers of a row
    no claim gives."""
    bad = []
    for cells in rows:
        first, result = cells[0], cells[1]
        mine = [c for c in CLAIMS if doc in c["docs"] and first.startswith(c["row"])]
        if not mine:
            bad.append(f"{doc}: headline row {first!r} has no claim in docs/claims.yaml")
            continue
        texts = [t for c in mine for t in rendered(c)]
        line = " | ".join(cells)
        bad += [f"{doc}: row {first!r} does not say {t!r} (its evidence does)" for t in texts if t not in line]
        bad += [
            f"{doc}: row {first!r} states {n} that no claim computes"
            for n in NUMBER.findall(result)
            if not any(n in t for t in texts)
        ]
    return bad


@pytest.mark.parametrize("doc", ["docs/RESULTS.md", "README.md"])
def test_every_headline_number_is_its_evidences(doc):
    rows = headline_rows(doc)
    assert len(rows) >= 5
    assert check(doc, rows) == []


def test_a_number_changed_by_hand_fails():
    rows = headline_rows("docs/RESULTS.md")
    row = next(r for r in rows if r[0].startswith("Meta-World few-shot, k = 5"))
    edited = [row[0], row[1].replace("50.2", "52.0"), *row[2:]]
    problems = check("docs/RESULTS.md", [edited])
    assert any("does not say 'AMPLIFY 50.2 % (s.d. 4.2)'" in p for p in problems)
    assert any("states 52.0 that no claim computes" in p for p in problems)


def test_every_claims_evidence_is_a_command_written_json_or_log():
    for claim in CLAIMS:
        raw = (ROOT / claim["json"]).read_text()
        assert "transcribed" not in raw[:2000], claim["json"]
        assert claim["json"].endswith((".json", ".log")), claim["json"]
