"""One interface over every source of episodes: Meta-World files, LIBERO HDF5 demos, video folders.

A reader lists ``EpisodeRef`` s and loads one episode at a time as a dict with the keys of
``amplify_wm.data.keys``, so memory does not grow with the dataset. Track files live beside, in
the reference layout ``<tracks_root>/<suite>/<task>_demo/demo_<i>.hdf5`` (see ``tracks.io``).
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Iterator
from typing import Any

from amplify_wm.data import keys
from amplify_wm.errors import UserError


class DataError(UserError, ValueError):
    """A file or value that does not match the layout we expect; the message says what and where."""


@dataclasses.dataclass(frozen=True, order=True)
class EpisodeRef:
    """Where an episode lives: ``suite`` (e.g. "metaworld"), ``task`` (e.g. "door-open"), index."""

    suite: str
    task: str
    index: int
    path: str = dataclasses.field(compare=False, default="")  # the file holding it

    @property
    def name(self) -> str:
        return f"{self.suite}/{self.task}/demo_{self.index}"


class EpisodeReader(abc.ABC):
    """Lists episodes and loads them one at a time."""

    #: camera / view names this reader yields under ``keys.IMAGES``.
    views: tuple[str, ...]

    @abc.abstractmethod
    def refs(self) -> list[EpisodeRef]:
        """All episodes, in a stable order."""

    @abc.abstractmethod
    def load(self, ref: EpisodeRef) -> dict[str, Any]:
        """One episode as a dict (keys in ``amplify_wm.data.keys``)."""

    def frames(self, ref: EpisodeRef, view: str, index) -> Any:
        """Frames ``index`` (int or sorted int array) of one view, (H W 3) or (k H W 3) uint8.

        Readers over HDF5 override this to read only those frames; the default loads the episode.
        """
        return self.load(ref)[keys.IMAGES][view][index]

    def instruction(self, ref: EpisodeRef) -> str:
        return self.load(ref)[keys.INSTRUCTION]

    def low_dim(self, ref: EpisodeRef) -> dict[str, Any]:
        """``PROPRIO`` (t d) and ``ACTIONS`` (t a) of one episode, whichever it has (none for video).

        Readers over HDF5 override this to read only those arrays; the default loads the episode.
        """
        episode = self.load(ref)
        return {k: episode[k] for k in (keys.PROPRIO, keys.ACTIONS) if k in episode}

    def __len__(self) -> int:
        return len(self.refs())

    def __iter__(self) -> Iterator[dict[str, Any]]:
        for ref in self.refs():
            yield self.load(ref)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Release open files (readers may keep HDF5 files open between loads)."""
