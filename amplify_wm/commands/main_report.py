"""The main job's report: the world-model sections, the stage table, the configs; then
``amplify_wm.report.write_report`` writes ``<out_dir>/report/report.html`` and its Markdown twin.

The branches add their own sections (``policy.main_job``, ``video_diffusion.main_job``); a branch
builds them with ``metric_rows`` and the classes of ``amplify_wm.report``.
"""

from __future__ import annotations

from pathlib import Path

from amplify_wm.report import Figure, Section, Table, write_report

TRACK_METRICS = ("mse", "pixel_accuracy", "delta_auc")
TRACK_COLUMNS = ["MSE ↓", "pixel acc ↑", "ΔAUC ↑"]
TINY_NOTE = (
    "These are tiny models trained for minutes on 2 demos per task: their numbers show that every "
    "part of the pipeline works, not what AMPLIFY can do. The experiments presets (configs/experiments/, "
    "docs/RESULTS.md) train the same code at a scale where the comparisons mean something."
)


def metric_rows(named: dict[str, dict | None], metrics: tuple[str, ...] = TRACK_METRICS) -> list[list]:
    """``{row name: {metric: value}}`` -> table rows in ``metrics`` order (a missing row or value: None)."""
    return [[name, *[(vals or {}).get(m) for m in metrics]] for name, vals in named.items()]


def stage_summary(stages) -> list[list]:
    """Rows for the report's stage table from the main job's ``StageLog`` (its ``records``): name, ran
    or skipped, seconds, peak RSS (MB)."""
    rows = []
    for name, rec in stages.records.items():
        rss = rec.get("peak_rss_mb") or {}
        rows.append(
            [
                name,
                "skipped (complete)" if rec.get("skipped") else "ran",
                rec.get("seconds"),
                round(max(rss.get("self", 0), rss.get("children", 0))) if rss else None,
            ]
        )
    return rows


def _figure(path: str | Path | None, caption: str) -> list[Figure]:
    return [Figure(path, caption)] if path and Path(path).is_file() else []


def world_model_sections(gen: dict, trackers: dict, tok: dict, fwd: dict, out: Path) -> list[Section]:
    """Data and tracks, the tokenizer, the forward model: each with its baselines from the same run."""
    return [_data_section(gen, trackers), _tokenizer_section(tok), _forward_section(fwd, out)]


def _data_section(gen: dict, trackers: dict) -> Section:
    return Section(
        "Demonstrations and keypoint tracks",
        text=[
            f"{gen['episodes_recorded']} successful scripted-expert episodes in MuJoCo (Meta-World), "
            f"{len(gen.get('tasks', {})) or 'all'} tasks; the expert succeeded in "
            f"{100 * gen['expert_success_rate']:.1f}% of its attempts (only successes are kept). "
            "Tracks: a 20×20 grid re-seeded every frame and followed 16 steps; `sim` is the simulator's "
            "ground truth, `opencv` the optical-flow tracker any video can use, zero motion the trivial "
            "baseline. Scored against `sim` on all points (most of the view is static background)."
        ],
        tables=[
            Table(
                ["tracker", *TRACK_COLUMNS],
                metric_rows(trackers["metrics"]),
                f"{trackers['windows']} windows of {trackers['demos']} demos, against the sim tracks",
            )
        ],
        figures=_figure(trackers.get("gif"), "the first demo: sim and opencv tracks side by side"),
    )


def _tokenizer_section(tok: dict) -> Section:
    mv = tok["moving_points"]
    decoding, argmax = tok.get("decode", "argmax"), "reconstruction_argmax" in tok
    return Section(
        "Motion tokenizer (FSQ, held-out reconstruction)",
        text=[
            f"Track velocities → discrete FSQ codes → tracks again, on {tok['windows']} held-out windows "
            f"({tok['episodes']} held-out episodes). Moving points ({100 * mv['share']:.1f}% of point-steps) "
            "are where a model differs from zero motion. Codebook: "
            f"{tok['codebook']['codes_used']} of {tok['codebook']['codebook_size']} codes used, perplexity "
            f"{tok['codebook']['perplexity']:.0f}. {tok['parameters'] / 1e6:.2f}M parameters. Decoding: "
            f"{decoding}" + (" (the paper's argmax beside it)." if argmax else ".")
        ],
        tables=[
            Table(
                ["", *TRACK_COLUMNS],
                metric_rows(
                    {
                        f"tokenizer ({decoding}), all points": tok["reconstruction"],
                        **({"tokenizer (argmax), all points": tok["reconstruction_argmax"]} if argmax else {}),
                        "zero motion, all points": tok["zero_motion"],
                        f"tokenizer ({decoding}), moving points": mv["reconstruction"],
                        **({"tokenizer (argmax), moving points": mv["reconstruction_argmax"]} if argmax else {}),
                        "zero motion, moving points": mv["zero_motion"],
                    }
                ),
                "reconstruction of the true tracks",
            )
        ],
        figures=_figure(tok.get("gif"), "held-out tracks: true vs reconstructed"),
    )


def _forward_section(fwd: dict, out: Path) -> Section:
    fmv = fwd["moving_points"]
    decode = fwd.get("decode", "argmax")
    plans = {
        f"AMPLIFY (greedy plan, {decode} decoding)": "amplify",
        **(
            {"AMPLIFY (greedy plan, argmax decoding: the paper's)": "amplify_argmax"} if "amplify_argmax" in fwd else {}
        ),
        f"AMPLIFY (sampled plan, {decode} decoding)": "amplify_sampled",
        "regression baseline": "regression",
        "zero motion": "zero_motion",
    }
    return Section(
        "Forward model: tracks predicted from an image and an instruction",
        text=[
            f"The forward model predicts the motion tokens autoregressively; the tokenizer decodes them into "
            f"tracks. Beside it, in the same run on the same {fwd['windows']} held-out windows: the "
            f"regression baseline (tracks regressed directly) and zero motion. Token accuracy (greedy) "
            f"{100 * fwd['token_accuracy']:.1f}%.",
            *_paired_text(fwd),
        ],
        tables=[
            Table(["plan", *TRACK_COLUMNS], metric_rows({k: fwd.get(v) for k, v in plans.items()}), "all points"),
            Table(
                ["plan", *TRACK_COLUMNS],
                metric_rows({k: fmv.get(v) for k, v in plans.items()}),
                f"moving points ({100 * fmv['share']:.1f}% of point-steps)",
            ),
            Table(
                ["paper (LIBERO, their protocol)", *TRACK_COLUMNS],
                metric_rows(fwd.get("paper_libero", {})),
                "for orientation only: another benchmark, models 50-100x larger",
            ),
        ],
        figures=_figure(fwd.get("gif"), "held-out tracks: true, AMPLIFY, regression")
        + _figure(out / "forward" / "learning_curves.png", "forward model: learning curves")
        + _figure(out / "tokenizer" / "learning_curves.png", "tokenizer: learning curves"),
    )


def _paired_text(fwd: dict) -> list[str]:
    """The greedy plans against the regression on the moving points, paired by held-out episode."""
    p = fwd.get("paired_moving", {}).get("amplify_minus_regression")
    if p is None:
        return []
    lo, hi = p["interval"]
    return [
        f"Moving-point ΔAUC, AMPLIFY minus regression: {p['difference']:+.3f} (bootstrap {100 * p['level']:.0f}% "
        f"interval over the {p['units']} held-out episodes {lo:+.3f} to {hi:+.3f}; ahead on {p['ahead']}, "
        f"behind on {p['behind']}). That is this evaluation's noise for these two trained models; another "
        "training seed moves the difference too."
    ]


def write(cfg, out: Path, sections: list[Section], stages, seconds: float) -> dict:
    import yaml

    from amplify_wm.config import to_dict

    overview = Section(
        "What ran",
        text=[
            TINY_NOTE,
            f"Total wall time of this invocation: {seconds / 60:.1f} min. A stage whose inputs and "
            "config are unchanged is skipped (its time is from the run that made it). Peak memory is the "
            "largest resident set of the main process or of any worker it started.",
        ],
        tables=[Table(["stage", "this run", "seconds", "peak RSS (MB)"], stage_summary(stages))],
    )
    configs = {"main job (resolved)": yaml.safe_dump(to_dict(cfg), sort_keys=False)}
    for path in sorted(out.glob("*/config.yaml")):
        configs[f"{path.parent.name} (resolved)"] = path.read_text()
    settings = Section(
        "Configs", text=["Every stage's fully resolved config, as written next to its outputs."], code=configs
    )
    return write_report(
        out / "report",
        cfg.title,
        [overview, *sections, settings],
        intro=[f"Outputs under `{out}`; the per-stage record is `{stages.path}`."],
    )
