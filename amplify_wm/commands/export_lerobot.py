"""``amplify-wm export lerobot``: our demos (Meta-World, LIBERO, or any source a reader opens) as a
LeRobot v3.0 dataset, for LeRobot users (``amplify_wm.data.lerobot.write_lerobot``)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from tqdm import tqdm

from amplify_wm.config import atomic_write_text, save_config
from amplify_wm.data.sources import SOURCES, open_reader


@dataclasses.dataclass
class ExportLeRobotConfig:
    """``amplify-wm export lerobot --source libero --data data/libero_object --out_dir data/lerobot/libero_object``:
    every episode of the source as a LeRobot v3.0 dataset: cameras as ``observation.images.<view>``
    (AV1 mp4 at ``crf``, lerobot's defaults), proprio as ``observation.state``, actions as ``action``,
    the instruction as the task; LIBERO frames upright (the true view). A killed export resumes at
    its first unfinished task, rewriting none it finished."""

    source: str = "metaworld"  # metaworld | libero | lerobot | video
    data: str = "data/metaworld"
    out_dir: str = "data/lerobot/metaworld"
    views: list[str] | None = None  # default: the source's default cameras
    tasks: list[str] | None = None  # default: all
    robot_type: str | None = None  # info.json's robot_type (default: sawyer for Meta-World, panda for LIBERO)
    codec: str = "libsvtav1"  # libsvtav1 (AV1, lerobot's default) | libx264 | ...: any encoder PyAV has
    crf: int = 30

    def __post_init__(self):
        if self.source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {self.source!r}")
        if not 0 <= self.crf <= 63:
            raise ValueError(f"crf must be in 0-63, got {self.crf}")


ROBOTS = {"metaworld": "sawyer", "libero": "panda"}


def export_lerobot(cfg: ExportLeRobotConfig) -> dict:
    from amplify_wm.data.lerobot import write_lerobot

    reader = open_reader(cfg.source, cfg.data, views=cfg.views, tasks=cfg.tasks)
    settings = {"source": cfg.source, "data": str(Path(cfg.data).resolve()), "tasks": cfg.tasks}
    out = Path(cfg.out_dir)
    save_config(cfg, out / "meta" / "export_config.yaml")
    with reader, tqdm(total=len(reader.refs()), desc="episodes", unit="ep", dynamic_ncols=True) as bar:
        report = write_lerobot(
            reader,
            out,
            robot_type=cfg.robot_type or ROBOTS.get(cfg.source, "unknown"),
            codec=cfg.codec,
            crf=cfg.crf,
            settings=settings,
            progress=bar,
        )
    atomic_write_text(out / "meta" / "export_report.json", json.dumps(report, indent=2))
    return report
