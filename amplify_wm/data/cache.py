"""Caches of per-sample encodings (frozen image tokens, tokenizer codes), built by every process.

Shape legend: s - samples of the dataset, ... - the encoding's own dims.

``build_sharded_cache`` encodes each sample of a dataset once into an HDF5 file. Under several
processes (``accelerate launch`` / ``torchrun``) each rank encodes a contiguous share on its own
device into a shard file, and the main process joins the shards in order into the final file,
written atomically: the cost of a cache divides by the number of processes, and no rank sits in
a barrier while one process encodes the whole dataset.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from pathlib import Path

import torch

from amplify_wm.data.hdf5 import atomic_h5, open_h5

log = logging.getLogger(__name__)

JOIN_ROWS = 1024  # rows copied per read when the shards are joined (bounded memory)


def _shard(n: int, rank: int, world: int) -> range:
    """Contiguous share of ``n`` items for ``rank`` (sizes differ by at most one)."""
    return range(rank * n // world, (rank + 1) * n // world)


def _shard_path(path: Path, rank: int, world: int) -> Path:
    return path.with_name(f".{path.stem}.shard{rank}of{world}.h5")


@torch.no_grad()
def build_sharded_cache(
    path: Path,
    name: str,
    dataset: torch.utils.data.Dataset,
    encode: Callable[[dict], torch.Tensor],
    dtype,
    batch_size: int = 32,
) -> Path:
    """``encode`` of every item of ``dataset``, stacked into ``path`` (HDF5 dataset ``name``), written atomically.

    Under several processes each rank encodes its own contiguous share on its own device and
    writes it to a shard file; the main process then joins the shards in order. No rank sits in a
    barrier while another encodes the whole dataset.
    """
    from accelerate import PartialState

    if len(dataset) == 0:
        raise ValueError(f"nothing to cache in {path}: the dataset is empty")
    state = PartialState(cpu=not torch.cuda.is_available())
    state.wait_for_everyone()  # every rank sees the same answer to "is it cached?"
    if path.is_file():
        return path
    rank, world = state.process_index, state.num_processes
    part = _shard_path(path, rank, world)
    share = _shard(len(dataset), rank, world)
    loader = torch.utils.data.DataLoader(
        torch.utils.data.Subset(dataset, share),
        batch_size=batch_size,
        shuffle=False,
        collate_fn=torch.utils.data.default_collate,
    )
    # 1. This rank's share.
    _write_share(part, name, loader, encode, len(share), dtype)
    state.wait_for_everyone()
    # 2. The main process joins the shards in rank order.
    if state.is_main_process:
        parts = [_shard_path(path, r, world) for r in range(world)]
        _join_shards(path, name, parts, len(dataset), dtype)
        for p in parts:
            p.unlink(missing_ok=True)
        log.info("cached %s of %d samples in %s (%d process(es))", name, len(dataset), path, world)
    state.wait_for_everyone()
    return path


def _write_share(part: Path, name: str, loader, encode, rows: int, dtype) -> None:
    """``encode`` of each batch of ``loader`` into ``part`` (``rows`` rows), written atomically."""
    with atomic_h5(part) as f:
        dset, i = None, 0
        for batch in loader:
            out = encode(batch).cpu().numpy().astype(dtype)
            if dset is None:
                dset = f.create_dataset(name, shape=(rows, *out.shape[1:]), dtype=dtype, chunks=(1, *out.shape[1:]))
            dset[i : i + len(out)] = out
            i += len(out)
        if dset is None:  # an empty share (more ranks than items)
            f.create_dataset(name, shape=(0,), dtype=dtype)


def _join_shards(path: Path, name: str, parts: list[Path], rows: int, dtype) -> None:
    """The shards' rows, in order, into ``path`` (``rows`` in all), written atomically, ``JOIN_ROWS`` at a time."""
    with atomic_h5(path) as f:
        dset, i = None, 0
        for p in parts:
            with open_h5(p) as src:
                block = src[name]
                if block.shape[0] == 0:
                    continue
                if dset is None:
                    dset = f.create_dataset(
                        name, shape=(rows, *block.shape[1:]), dtype=dtype, chunks=(1, *block.shape[1:])
                    )
                for j in range(0, block.shape[0], JOIN_ROWS):
                    chunk = block[j : j + JOIN_ROWS]
                    dset[i : i + len(chunk)] = chunk
                    i += len(chunk)


class CachedRows:
    """Row ``i`` of one dataset of a cache file as a float32 tensor, read on demand.

    The HDF5 handle is opened on first use in each process (DataLoader workers get their own)
    and is never pickled, so a dataset holding this can go to worker processes.
    """

    def __init__(self, path: str | Path, name: str):
        self.path, self.name = Path(path), name
        self._h5, self._pid = None, None

    def __getitem__(self, i: int) -> torch.Tensor:
        if self._h5 is None or self._pid != os.getpid():
            self._h5, self._pid = open_h5(self.path), os.getpid()
        return torch.from_numpy(self._h5[self.name][i].astype("float32"))

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_h5": None, "_pid": None}
