"""The experiment's table: success per task and run, mean +- standard error, in the paper's layout."""

from __future__ import annotations

import math
import statistics

from amplify_wm.seeds import permutation_test


def _pct(p: float) -> str:
    return "-" if p is None or math.isnan(p) else f"{100 * p:.1f}"


def short_task_names(tasks: list[str]) -> list[str]:
    """Column labels: without the suite prefix and the words every task name shares at its start and
    end (LIBERO-Object's ``libero_object/pick_up_the_milk_and_place_it_in_the_basket`` -> ``milk``)."""
    names = [t.split("/", 1)[-1] for t in tasks]
    if len(names) < 2:
        return names
    words = [n.split("_") for n in names]
    head = 0
    while all(len(w) > head + 1 and w[head] == words[0][head] for w in words):
        head += 1
    tail = 0
    while all(len(w) > head + tail + 1 and w[-1 - tail] == words[0][-1 - tail] for w in words):
        tail += 1
    short = ["_".join(w[head : len(w) - tail]) for w in words]
    return short if len(set(short)) == len(short) else names


def results_table(results: dict) -> str:
    """The paper's layout: one row per policy, success (%) per task, mean +- standard error, episodes."""
    lines = [f"# {results['name']}", ""]
    if results["description"]:
        lines += [results["description"], ""]
    lines += _protocol_lines(results) + _split_lines(results)
    tasks = results["tasks"]
    head = ["run", "method", results["x_label"], *short_task_names(tasks), "mean ± s.e.", "episodes"]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    rows = list(results["runs"]) + ([results["expert"]] if results.get("expert") else [])
    for r in rows:
        cells = [
            r["name"],
            r["method"],
            str(r.get("x", "")),
            *[_pct(r["tasks"][t]["success_rate"]) if t in r["tasks"] else "-" for t in tasks],
            f"{_pct(r['mean_success'])} ± {_pct(r['mean_stderr'])}",
            str(r["episodes"]),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += _group_rows(results["runs"], tasks) + _difference_lines(results)
    return "\n".join(lines) + "\n"


def _protocol_lines(results: dict) -> list[str]:
    """How every row was evaluated: the init states (LIBERO) or the seeds and cameras (Meta-World)."""
    ev = results["eval"]
    if ev.get("simulator") == "libero":
        lib = ev["libero"]
        first, n = lib["first_init"], lib["episodes"]
        return [
            f"Success (%) per {lib['suite']} task from its init states {first}-{first + n - 1} ({n} per task), "
            f"{lib['settle_steps']} settling steps, at most {lib['max_env_steps']} control steps; mean over tasks "
            "+- its standard error (the task rates' binomial errors combined). Every row from the same init "
            "states.",
            "",
        ]
    cams = ev.get("cameras") or ["the bundle's cameras"]
    return [
        f"Success (%) over {ev['seeds']} seeds x {len(cams)} camera(s) ({', '.join(cams)}) per task, seed "
        f"base {ev['seed_base']}, at most {ev['max_env_steps']} simulator steps; mean over tasks +- its "
        "standard error (the task rates' binomial errors combined). Every row on the same seeds.",
        "",
    ]


def _split_lines(results: dict) -> list[str]:
    """Which tasks' actions the inverse models saw, and which are held out (zero-shot), if split."""
    if not results.get("split"):
        return []
    s = results["split"]
    counts = sorted({len(r["train_tasks"]) for r in results["runs"] if r.get("train_tasks")})
    which = (
        f"the actions of the first {' / '.join(map(str, counts))} (per run) of"
        if counts and counts != [len(s["train_tasks"])]
        else "the actions of"
    )
    return [
        f"Inverse models trained on {which} {', '.join(s['train_tasks'])}; evaluated on the "
        f"held-out {', '.join(s['held_out_tasks'])} (forward models on the videos of all tasks).",
        "",
    ]


def _group_rows(runs: list[dict], tasks: list[str]) -> list[str]:
    """Several runs of one method and condition (training seeds): their mean, and their spread."""
    lines = []
    for (method, x), same in group_runs(runs).items():
        if len(same) > 1:
            per_task = [
                statistics.mean(r["tasks"][t]["success_rate"] for r in same)
                if all(t in r["tasks"] for r in same)
                else None
                for t in tasks
            ]
            means = [r["mean_success"] for r in same]
            cells = [
                f"*mean of {len(same)} runs*",
                method,
                x,
                *[_pct(v) for v in per_task],
                f"{_pct(statistics.mean(means))} ± {_pct(statistics.stdev(means))} (s.d. over runs)",
                str(sum(r["episodes"] for r in same)),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return lines


def _difference_lines(results: dict) -> list[str]:
    """The methods' differences over training seeds, with the exact permutation p of each."""
    diffs = method_differences(results["runs"])
    if not diffs:
        return []
    lines = [
        "",
        "Differences over training seeds (mean success, points). p: the exact two-sided permutation "
        "test over the runs' mean success rates; its floor is the smallest p those runs can give "
        "(0.10 for 3 seeds against 3, 0.33 for 2 against 2), so p at its floor is as strong as so few "
        "seeds can say:",
        "",
        f"| {results['x_label']} | methods | difference | ratio | s.d. over runs | runs | p (floor) |",
        "|---|---|---|---|---|---|---|",
    ]
    for d in diffs:
        ratio = "-" if d["ratio"] is None else f"{d['ratio']:.2f}×"
        lines.append(
            f"| {d['x']} | {d['a']} − {d['b']} | {100 * d['difference']:+.1f} | {ratio} | "
            f"{_pct(d['sd_a'])} / {_pct(d['sd_b'])} | {d['runs_a']} / {d['runs_b']} | "
            f"{d['p']:.2f} ({d['p_floor']:.2f}) |"
        )
    return lines


def group_runs(rows: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """(method, condition) -> its runs (several: training seeds), in the order listed."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["method"], str(r.get("x", ""))), []).append(r)
    return groups


def method_differences(rows: list[dict]) -> list[dict]:
    """Per condition, the first-listed method against each other one, where both have >= 2 runs
    (training seeds): the difference and ratio of their mean success, each one's standard deviation
    over its runs, and the exact permutation p of the difference with its floor (``amplify_wm.seeds``)."""

    groups = group_runs(rows)
    methods = list(dict.fromkeys(r["method"] for r in rows))
    out = []
    for x in dict.fromkeys(str(r.get("x", "")) for r in rows):
        for b in methods[1:]:
            ra, rb = groups.get((methods[0], x), []), groups.get((b, x), [])
            if len(ra) < 2 or len(rb) < 2:
                continue
            ma, mb = (statistics.mean(r["mean_success"] for r in g) for g in (ra, rb))
            sa, sb = (statistics.stdev(r["mean_success"] for r in g) for g in (ra, rb))
            test = permutation_test([r["mean_success"] for r in ra], [r["mean_success"] for r in rb])
            out.append(
                {
                    "x": x,
                    "a": methods[0],
                    "b": b,
                    "difference": ma - mb,
                    "ratio": ma / mb if mb > 0 else None,
                    "sd_a": sa,
                    "sd_b": sb,
                    "runs_a": len(ra),
                    "runs_b": len(rb),
                    "p": test["p"],
                    "p_floor": test["floor"],
                }
            )
    return out
