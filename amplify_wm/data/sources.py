"""One factory for every episode source, so the tracker, the datasets and the viewers open data alike."""

from __future__ import annotations

from amplify_wm.data.reader import EpisodeReader

SOURCES = ("metaworld", "libero", "lerobot", "video")


def open_reader(
    source: str,
    data: str,
    views: list[str] | tuple[str, ...] | None = None,
    image_size: tuple[int, int] | None = None,
    suite: str | None = None,
    tasks: list[str] | None = None,
    orientation: str | None = None,
) -> EpisodeReader:
    """A reader for ``source`` (one of ``SOURCES``) at path ``data``; imports only what it needs.

    ``orientation`` (LIBERO: default ``flip_vertical``, the true view, turns its upside-down frames upright;
    LeRobot: default ``none``) says how stored frames are turned upright. For a
    video folder, ``views`` is one name, what its single view is called (default ``video``): the
    camera the videos were filmed with, so a forward model trained on them bundles with an inverse
    model trained on that camera's robot data.
    """
    if source == "metaworld":
        from amplify_wm.data.metaworld import MetaWorldReader

        return MetaWorldReader(data, views=views, image_size=image_size, tasks=tasks)
    if orientation is not None and source not in ("libero", "lerobot"):
        raise ValueError(f"orientation applies to source libero and lerobot only, got source={source!r}")
    if tasks is not None and source not in ("metaworld", "libero", "lerobot"):
        raise ValueError(
            f"selecting tasks is supported for source metaworld, libero and lerobot, got source={source!r}"
        )
    if source == "libero":
        from amplify_wm.data.libero import LiberoReader

        kw = {"views": tuple(views)} if views else {}
        if orientation is not None:
            kw["orientation"] = orientation
        return LiberoReader(data, suite=suite, image_size=image_size, tasks=tasks, **kw)
    if source == "lerobot":
        from amplify_wm.data.lerobot import LeRobotReader

        kw = {"orientation": orientation} if orientation is not None else {}
        return LeRobotReader(data, views=views, suite=suite, image_size=image_size, tasks=tasks, **kw)
    if source == "video":
        from amplify_wm.data.video import VideoFolderReader

        if views is not None and len(views) != 1:
            raise ValueError(
                f"a video folder has one view: views takes one name, the camera the videos were filmed "
                f"with (e.g. [agentview], to match a robot dataset's inverse model), got {list(views)}"
            )
        kw = {"view": views[0]} if views else {}
        return VideoFolderReader(data, suite=suite, image_size=image_size, **kw)
    raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
