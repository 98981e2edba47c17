"""One trainer for every stage, over ``accelerate``.

Any model honouring ``forward(batch) -> (loss, metrics)`` trains here: gradient accumulation,
mixed precision (bf16/fp16 on GPU, fp32 on CPU), clipping on synchronised steps, optional EMA
(diffusers' ``EMAModel``), AdamW with linear warm-up and cosine decay, periodic evaluation,
trackers (TensorBoard by default), tqdm, seeds, atomic checkpoints and exact resume.

Output folder::

    <out_dir>/
      checkpoints/step_000100/    written atomically (a .partial folder, then rename)
        state/                    accelerator.save_state: weights, optimizer, RNG states
        model/                    config.json + model.safetensors (EMA weights if EMA is on)
        ema.safetensors           EMA shadow weights (if EMA is on)
        trainer_state.json        step, scheduler, EMA counters, the run's config
      model/                      the final model (EMA weights if EMA is on)
      train_log.jsonl             one line per logged step
      world.json                  who trained: world size, backend, each rank's samples and weights checksum
      learning_curves.png         train / validation loss and validation metrics over steps
      logs/                       tracker files

Exact resume: the data order is a function of (seed, epoch) alone, computed per process, so a
resumed run reads the same batches in the same order; the RNG states (dropout) come back from
``save_state``. The loss sequence after ``--resume`` equals the uninterrupted run's.

Several processes: each takes its own shard of every epoch's permutation; dropout and
augmentation (in the process and in its data-loader workers) are seeded by seed + rank, so the
ranks do not draw the same noise; logged training metrics are averaged over the ranks;
validation scores every held-out sample exactly once across the ranks (rank r takes samples
r, r + world, ...) and the log says how many were scored. At the end, ``world.json`` records what
every rank did, gathered from the ranks themselves: the samples it trained on in this run and a
checksum of its weights (equal on every rank when the gradients were synchronised).

Batch arithmetic: one optimizer step sees ``batch_size x grad_accum x processes`` samples (the
paper: 64 x 4 x 1 = 256; on 8 GPUs 32 x 1 x 8 keeps 256).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import math
import os
import random
import re
import shutil
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from accelerate import Accelerator
from accelerate.utils import set_seed
from safetensors.torch import load_file, save_file
from tqdm import tqdm

from amplify_wm.config import ConfigError, atomic_write_text, require_positive
from amplify_wm.errors import NonFiniteLoss
from amplify_wm.pretrained import CheckpointError, PretrainedModel, commit_dir, config_diff

log = logging.getLogger(__name__)

STEP_DIR = re.compile(r"^step_(\d+)$")


@dataclasses.dataclass
class TrainConfig:
    """Optimisation and bookkeeping shared by every stage (paper Table "Hyperparameters")."""

    steps: int = 50_000  # optimizer steps (paper: ~50k for the LIBERO tokenizer)
    # Training seconds after which the run stops early (None = no limit): the step during which
    # ``time_s`` (optimizer steps only, evaluation and checkpoints excluded, carried through resumes)
    # reaches it is the last, logged, evaluated and saved as step ``steps`` would be. The learning-rate
    # schedule still spans ``steps``; a later resume without the limit goes on to ``steps``.
    time_limit_s: float | None = None
    batch_size: int = 256  # samples per micro-batch per process (paper: 256)
    grad_accum: int = 4  # micro-batches per optimizer step (paper: 4)
    lr: float = 1e-4  # paper: 1e-4
    weight_decay: float = 0.01
    betas: tuple[float, float] = (0.9, 0.999)
    warmup_steps: int = 1000  # linear warm-up from 0
    schedule: Literal["cosine", "constant"] = "cosine"  # after warm-up
    min_lr_ratio: float = 0.1  # cosine floor as a share of lr
    clip_grad: float | None = 1.0  # max gradient norm; None = no clipping
    # auto: bf16 on a capable GPU, fp32 on CPU; bf16_native: also bf16 on a CPU with native bf16 (else fp32)
    mixed_precision: Literal["auto", "bf16_native", "no", "bf16", "fp16"] = "auto"
    ema: bool = False
    ema_decay: float = 0.999
    eval_every: int = 1000  # steps between evaluations (0 = only at the end)
    eval_batches: int | None = None  # validation batches per process per evaluation (None = every sample once)
    save_every: int = 1000  # steps between checkpoints (0 = only at the end)
    keep_checkpoints: int = 2  # newest checkpoints kept
    log_every: int = 50
    seed: int = 0
    num_workers: int = 2  # data-loader processes per training process
    tracker: Literal["tensorboard", "wandb", "none"] = "tensorboard"
    progress: bool = True
    resume: bool = False  # continue from the newest checkpoint in out_dir

    def __post_init__(self):
        require_positive(self, "steps", "batch_size", "grad_accum", "log_every", "keep_checkpoints")
        for name in ("warmup_steps", "eval_every", "save_every", "num_workers"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ValueError(f"time_limit_s must be > 0 or null, got {self.time_limit_s}")
        if not 0.0 <= self.min_lr_ratio <= 1.0:
            raise ValueError(f"min_lr_ratio must be in [0, 1], got {self.min_lr_ratio}")
        if not 0.0 < self.ema_decay < 1.0:
            raise ValueError(f"ema_decay must be in (0, 1), got {self.ema_decay}")
        if self.clip_grad is not None and not self.clip_grad > 0:
            raise ValueError(f"clip_grad must be > 0 or null, got {self.clip_grad}")


def lr_factor(step: int, cfg: TrainConfig) -> float:
    """Multiplier of ``cfg.lr`` at optimizer step ``step`` (0-based): warm-up, then cosine or constant."""
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    if cfg.schedule == "constant":
        return 1.0
    progress = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return cfg.min_lr_ratio + (1 - cfg.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * min(1.0, progress)))


class EpochSampler(torch.utils.data.Sampler):
    """This process's share of a permutation that depends on (seed, epoch) only.

    Every process draws the same permutation and takes every ``world``-th index, truncated so
    all processes see the same number of samples. ``start`` skips samples already consumed in
    the current epoch (exact resume without reading them).
    """

    def __init__(self, size: int, seed: int, rank: int = 0, world: int = 1, shuffle: bool = True):
        self.size, self.seed, self.rank, self.world, self.shuffle = size, seed, rank, world, shuffle
        self.epoch, self.start = 0, 0

    def set_epoch(self, epoch: int, start: int = 0) -> None:
        self.epoch, self.start = epoch, start

    def _indices(self) -> list[int]:
        if self.shuffle:
            g = torch.Generator().manual_seed(self.seed * 1_000_003 + self.epoch)
            order = torch.randperm(self.size, generator=g).tolist()
        else:
            order = list(range(self.size))
        per_rank = self.size // self.world
        return order[self.rank : per_rank * self.world : self.world]

    def __iter__(self) -> Iterator[int]:
        return iter(self._indices()[self.start :])

    def __len__(self) -> int:
        return self.size // self.world - self.start


# Stacks tensors and keeps strings (instructions) as lists: torch's collate does exactly that.
default_collate = torch.utils.data.default_collate


def param_groups(model: torch.nn.Module, cfg: TrainConfig) -> list[dict]:
    """AdamW groups by (weight decay, learning-rate scale); empty groups are left out."""
    scales = model.lr_scales() if hasattr(model, "lr_scales") else {}
    groups: dict[tuple[bool, float], list] = {}
    for name, p in model.named_parameters():
        if not p.requires_grad:
            continue
        scale = next((f for prefix, f in scales.items() if name.startswith(prefix)), 1.0)
        groups.setdefault((p.ndim >= 2, scale), []).append(p)
    return [
        {"params": ps, "weight_decay": cfg.weight_decay if decay else 0.0, "lr": cfg.lr * scale}
        for (decay, scale), ps in sorted(groups.items(), key=lambda kv: (not kv[0][0], kv[0][1]))
    ]


def _batch_len(batch: dict) -> int:
    """Samples in a collated batch: the leading size of its first tensor."""
    for v in batch.values():
        if isinstance(v, torch.Tensor):
            return int(v.shape[0])
    raise ValueError("a batch holds no tensor")


def _seed_worker(worker_id: int) -> None:
    """numpy and ``random`` in a data-loader worker from its torch seed (torch seeds only itself)."""
    import random

    import numpy as np

    seed = torch.initial_seed() % 2**32
    np.random.seed(seed)
    random.seed(seed)


def _worker_context():
    """Fork data-loader workers where the platform forks safely (Linux), even in a process that was
    itself spawned (``train_side_by_side``), which would otherwise spawn its workers too: a spawned
    worker imports torch and the package again, and the workers restart every epoch."""
    import multiprocessing
    import sys

    return multiprocessing.get_context("fork") if sys.platform.startswith("linux") else None


VALIDATION_SEED = 0  # validation's random draws (timesteps, noise) start here, whatever the model or run


@contextlib.contextmanager
def _rng_untouched(device: torch.device) -> Iterator[None]:
    """Run a block without moving the random streams training draws from (torch on the CPU and the
    device, numpy, Python): a validation pass - its DataLoader draws a seed - must not change what
    training samples next, so how often a run evaluates does not change the run."""
    np_state, py_state = np.random.get_state(), random.getstate()
    cuda = device.type == "cuda"
    with torch.random.fork_rng(devices=[device] if cuda else [], device_type="cuda" if cuda else None):
        yield
    np.random.set_state(np_state)
    random.setstate(py_state)


def to_device(batch: dict, device: torch.device | str) -> dict:
    """A batch's tensors on ``device``; other values (instructions, names) as they are."""
    return {k: v.to(device, non_blocking=True) if isinstance(v, torch.Tensor) else v for k, v in batch.items()}


def cpu_has_native_bf16() -> bool:
    """Whether oneDNN runs bf16 convolutions and matmuls natively on this CPU (AVX-512 BF16 or AMX)."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):  # a build without oneDNN: no native bf16 kernels
        return False


def resolve_mixed_precision(choice: str) -> str:
    """``auto`` -> bf16 on a GPU that has it, fp32 ("no") elsewhere; ``bf16_native`` -> the same, and
    bf16 on a CPU with native bf16 too.

    bf16 on a CPU is autocast (convolutions and matmuls in bf16, weights and optimiser in fp32): 1.76x
    faster per step for the 64 px video preset on a CPU with AVX-512 BF16, but emulated without it,
    and then far slower than fp32 (the 64 px preset's step 24x slower on an AVX2-only CPU;
    ``benchmarks/bench_video_precision.py``).
    So presets that want it on the CPU ask for ``bf16_native``, and an explicit ``bf16`` on such a
    CPU is kept (numerics tests want it) but warned about. ``auto``, every stage's default, keeps the
    CPU in fp32 whatever its instructions, so CPU-scale results do not depend on the CPU's model.
    """
    on_gpu = torch.cuda.is_available()
    if choice in ("auto", "bf16_native"):
        if on_gpu:
            return "bf16" if torch.cuda.is_bf16_supported() else "no"
        return "bf16" if choice == "bf16_native" and cpu_has_native_bf16() else "no"
    if choice == "fp16" and not on_gpu:
        raise ValueError("mixed_precision=fp16 needs a GPU; use 'no' (or 'bf16') on CPU")
    if choice == "bf16" and not on_gpu and not cpu_has_native_bf16():
        log.warning(
            "mixed_precision bf16 on a CPU without native bf16 (no AVX-512 BF16 or AMX): autocast is "
            "emulated and far slower than fp32 here; use mixed_precision bf16_native or no"
        )
    return choice


def _release_other_precision(mixed_precision: str) -> None:
    """accelerate keeps one precision per process and refuses an Accelerator with another. Stages run
    one after the other in one process (the main job, experiments, tests) may differ in precision, so
    drop the precision state of the finished stage's Accelerator; the process group (PartialState)
    stays as it is."""
    from accelerate.state import AcceleratorState

    state = AcceleratorState._shared_state
    if state and state.get("_mixed_precision") not in (None, mixed_precision):
        AcceleratorState._reset_state(reset_partial_state=False)


def latest_checkpoint(out_dir: str | os.PathLike) -> Path | None:
    root = Path(out_dir) / "checkpoints"
    if not root.is_dir():
        return None
    steps = [(int(m.group(1)), p) for p in root.iterdir() if (m := STEP_DIR.match(p.name)) and p.is_dir()]
    return max(steps)[1] if steps else None


def _flat(tree: dict, prefix: str = "") -> dict:
    """Nested config -> flat scalars for trackers (TensorBoard's hparams take scalars only)."""
    out = {}
    for k, v in tree.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v if isinstance(v, (int, float, str, bool)) else str(v)
    return out


class Trainer:
    """Trains ``model`` on ``train_set``; evaluates on ``val_set``; checkpoints to ``out_dir``.

    ``run_config`` is the stage's whole resolved config (a dict): it is saved in every
    checkpoint, logged to the trackers, and compared on resume (a changed model config fails).
    ``model_extra`` goes into every saved ``config.json`` next to the model config.
    """

    def __init__(
        self,
        model: PretrainedModel,
        train_set: torch.utils.data.Dataset,
        val_set: torch.utils.data.Dataset | None,
        cfg: TrainConfig,
        out_dir: str | os.PathLike,
        run_config: dict[str, Any] | None = None,
        collate_fn: Callable[[list[dict]], dict] = default_collate,
        model_extra: dict[str, Any] | None = None,
    ):
        self.cfg = cfg
        self.out_dir = Path(out_dir)
        self.run_config = run_config or {}
        self.collate_fn = collate_fn
        self.model_extra = model_extra or {}  # written into every saved config.json (e.g. the data config)
        trackers = None if cfg.tracker == "none" else cfg.tracker
        precision = resolve_mixed_precision(cfg.mixed_precision)
        _release_other_precision(precision)
        self.accelerator = Accelerator(
            # Without a GPU, say so: accelerate then runs several launched processes over gloo
            # (otherwise each process of `accelerate launch --multi_gpu` on CPU trains alone).
            cpu=not torch.cuda.is_available(),
            gradient_accumulation_steps=cfg.grad_accum,
            mixed_precision=precision,
            log_with=trackers,
            project_dir=str(self.out_dir / "logs"),
        )
        acc = self.accelerator
        self._check_split_sizes(train_set, val_set)
        self.train_set, self.val_set = train_set, val_set
        self.sampler = EpochSampler(len(train_set), cfg.seed, acc.process_index, acc.num_processes)
        self.loader = self._loader(train_set, self.sampler)
        self.batches_per_epoch = len(self.sampler) // cfg.batch_size
        log.info(
            "training: %d samples per optimizer step = batch_size %d x grad_accum %d x %d process(es)",
            self.total_batch,
            cfg.batch_size,
            cfg.grad_accum,
            acc.num_processes,
        )
        self._build_optimizer(model)
        self.step = 0
        self.samples_read = 0  # training samples this process consumed in this run (not carried through resumes)
        # Training time so far, evaluation excluded (wall and this process's CPU, all threads), carried
        # through resumes: runs of different models compare at equal time (`time_s`, `cpu_s` in the log).
        self.time_s = self.cpu_s = 0.0

    def _check_split_sizes(self, train_set, val_set) -> None:
        """At least one batch to train on, and a share of the validation split for every process."""
        cfg, acc = self.cfg, self.accelerator
        if len(train_set) < cfg.batch_size * acc.num_processes:
            raise ConfigError(
                f"the training split has {len(train_set)} samples, fewer than one batch "
                f"({cfg.batch_size} x {acc.num_processes} processes); lower train.batch_size"
            )
        if val_set is not None and len(val_set) < acc.num_processes:
            raise ConfigError(
                f"the validation split has {len(val_set)} samples, fewer than the {acc.num_processes} "
                "processes; every process scores a share of it"
            )

    def _build_optimizer(self, model: PretrainedModel) -> None:
        """The optimizer, its schedule and (with ``ema``) the weights' moving average; the model prepared."""
        cfg, acc = self.cfg, self.accelerator
        # 1. Optimizer: no weight decay on biases, norms and embeddings (1-D parameters); a model
        # may scale the learning rate of some parameters (``lr_scales()``: name prefix -> factor).
        optimizer = torch.optim.AdamW(param_groups(model, cfg), lr=cfg.lr, betas=tuple(cfg.betas))
        # The schedule is stepped by hand once per optimizer step (accelerate's prepared
        # scheduler would step once per process).
        self.scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: lr_factor(s, cfg))
        self.model, self.optimizer = acc.prepare(model, optimizer)
        self.raw_model: PretrainedModel = acc.unwrap_model(self.model)
        self.ema = None
        if cfg.ema:
            from diffusers.training_utils import EMAModel  # imported only when asked: diffusers is heavy

            self.ema = EMAModel(self.raw_model.parameters(), decay=cfg.ema_decay)
            self.ema.to(acc.device)

    @property
    def total_batch(self) -> int:
        """Samples per optimizer step over all processes."""
        return self.cfg.batch_size * self.cfg.grad_accum * self.accelerator.num_processes

    # ------------------------------------------------------------------ data
    def _loader(self, dataset, sampler) -> torch.utils.data.DataLoader:
        return torch.utils.data.DataLoader(
            dataset,
            batch_size=self.cfg.batch_size,
            sampler=sampler,
            drop_last=True,
            num_workers=self.cfg.num_workers,
            collate_fn=self.collate_fn,
            persistent_workers=False,
            pin_memory=torch.cuda.is_available(),
            generator=torch.Generator(),  # keeps the global RNG (dropout) untouched; seeded per epoch and rank
            worker_init_fn=_seed_worker,
            multiprocessing_context=_worker_context() if self.cfg.num_workers else None,
        )

    def _batches(self) -> Iterator[dict]:
        """Micro-batches from the current position on, epoch after epoch."""
        consumed = self.step * self.cfg.grad_accum
        epoch, offset = divmod(consumed, self.batches_per_epoch)
        while True:
            self.sampler.set_epoch(epoch, start=offset * self.cfg.batch_size)
            # Worker seeds (augmentation in workers) are drawn from this generator: a function of
            # (seed, rank, epoch), so ranks differ and runs repeat. (Mid-epoch, a resumed worker
            # starts from its epoch seed, not from where the killed one stopped.)
            self.loader.generator.manual_seed(
                (self.cfg.seed * 1_000_003 + epoch) * 1_009 + self.accelerator.process_index
            )
            for batch in self.loader:
                yield to_device(batch, self.accelerator.device)
            epoch, offset = epoch + 1, 0

    # ------------------------------------------------------------------ training
    def fit(self) -> dict[str, float]:
        cfg, acc = self.cfg, self.accelerator
        # 1. Resume or start fresh.
        if acc.is_main_process:
            self._remove_partials()
        acc.wait_for_everyone()
        # Dropout and in-process augmentation differ per rank (the weights were drawn before, with
        # the shared seed); a resume then restores each rank's own RNG states.
        set_seed(cfg.seed, device_specific=True)
        if cfg.resume:
            self._resume()
        resumed_at = self.step
        if acc.is_main_process:
            self.out_dir.mkdir(parents=True, exist_ok=True)
        if cfg.tracker != "none":
            acc.init_trackers("train", config=_flat(self.run_config))
        self.model.train()
        batches = self._batches()
        bar = tqdm(
            total=cfg.steps,
            initial=self.step,
            disable=not (cfg.progress and acc.is_main_process),
            desc="train",
            dynamic_ncols=True,
        )
        try:  # the bar is closed before any error is printed, so the error is the last line
            last_eval = self._train_loop(batches, bar)
        finally:
            bar.close()
            # Shut the data-loader workers down now: a suspended generator keeps them alive until the
            # garbage collector finds it, stages later, and pays their shutdown then.
            batches.close()
        # 4. The final model, what every process did, and the learning curves. A resumed run that had
        # nothing left to train keeps the model it wrote when it finished (byte for byte: its fingerprint,
        # which later stages record, stays valid).
        trained = self.step > resumed_at  # the same on every rank
        if trained or not (self.out_dir / "model" / "model.safetensors").is_file():
            self._save_model(self.out_dir / "model")
        if trained:  # world.json describes the run that trained
            self._record_world()
        self._plot()
        acc.wait_for_everyone()
        if cfg.tracker != "none":
            acc.end_training()
        return {"step": self.step, **{f"val/{k}": v for k, v in last_eval.items()}}

    def _train_loop(self, batches: Iterator[dict], bar: tqdm) -> dict[str, float]:
        """Optimizer steps up to ``cfg.steps`` (or ``cfg.time_limit_s``) with logging, evaluation and checkpoints;
        the last evaluation."""
        cfg, acc = self.cfg, self.accelerator
        last_eval: dict[str, float] = {}
        if self._out_of_time():  # a resumed run that had already used its time trains nothing more
            return last_eval
        # 2. Optimizer steps, each over `grad_accum` micro-batches.
        while self.step < cfg.steps:
            t0, c0 = time.perf_counter(), time.process_time()
            sums: dict[str, float] = {}
            for _ in range(cfg.grad_accum):
                batch = next(batches)
                self.samples_read += _batch_len(batch)
                with acc.accumulate(self.model), acc.autocast():
                    loss, metrics = self.model(batch)
                    self._check_finite(loss)
                    acc.backward(loss)
                    if acc.sync_gradients:
                        if cfg.clip_grad is not None:
                            sums["grad_norm"] = float(acc.clip_grad_norm_(self.model.parameters(), cfg.clip_grad))
                    self.optimizer.step()
                    self.optimizer.zero_grad(set_to_none=True)
                for k, v in {"loss": loss, **metrics}.items():
                    if k.startswith("_"):  # bookkeeping (e.g. "_weights"), not a logged value
                        continue
                    sums[k] = (
                        sums.get(k, 0.0) + float(v.detach() if isinstance(v, torch.Tensor) else v) / cfg.grad_accum
                    )
            self.scheduler.step()
            if self.ema is not None:
                self.ema.step(self.raw_model.parameters())
            self.step += 1
            self.time_s += time.perf_counter() - t0
            self.cpu_s += time.process_time() - c0
            bar.update(1)
            last = self.step == cfg.steps or self._out_of_time()
            # 3. Logging, evaluation, checkpoints.
            if self.step % cfg.log_every == 0 or last:
                record = {
                    "step": self.step,
                    "lr": self.scheduler.get_last_lr()[0],
                    **self._mean_over_ranks(sums),
                    "time_s": round(self.time_s, 3),
                    "cpu_s": round(self.cpu_s, 3),
                }
                self._log(record, "train")
                bar.set_postfix(loss=f"{sums['loss']:.4f}", refresh=False)
            if self.val_set is not None and ((cfg.eval_every and self.step % cfg.eval_every == 0) or last):
                last_eval = self.evaluate()
                self._log(
                    {"step": self.step, **last_eval, "time_s": round(self.time_s, 3), "cpu_s": round(self.cpu_s, 3)},
                    "val",
                )
                self._plot()
            if (cfg.save_every and self.step % cfg.save_every == 0) or last:
                self.save_checkpoint()
            if last:
                break
        return last_eval

    def _out_of_time(self) -> bool:
        """Whether ``train.time_limit_s`` is reached (logged once when it is); every rank must call this at
        the same steps, and all of them then agree (the main process's clock decides)."""
        limit = self.cfg.time_limit_s
        if limit is None:
            return False
        acc = self.accelerator
        out = self.time_s >= limit
        if acc.num_processes > 1:  # every rank must stop at the same step, or DDP hangs
            from accelerate.utils import broadcast

            out = bool(broadcast(torch.tensor(float(out), device=acc.device), from_process=0))
        if not out:
            return False
        if self.step < self.cfg.steps:
            log.info(
                "train.time_limit_s %.1f reached after %.1f s of training: stopping at step %d of %d "
                "(saved; train.resume goes on from here)",
                limit,
                self.time_s,
                self.step,
                self.cfg.steps,
            )
        return True

    def _record_world(self) -> dict[str, Any]:
        """``world.json`` (written by the main process; every rank must call this): the process count,
        backend and precision, and from each rank - gathered, not assumed - the training samples it
        read in this run and a float64 checksum of its weights."""
        acc = self.accelerator
        with torch.no_grad():
            checksum = sum(float(p.detach().double().sum()) for p in self.raw_model.parameters())
        mine = torch.tensor([[float(self.samples_read), checksum]], dtype=torch.float64, device=acc.device)
        rows = acc.gather(mine).cpu().tolist() if acc.num_processes > 1 else mine.cpu().tolist()  # (world, 2)
        record = {
            "world_size": acc.num_processes,
            "distributed_type": str(acc.distributed_type.value),
            "backend": acc.state.backend,
            "mixed_precision": acc.mixed_precision,
            "step": self.step,
            "total_batch": self.total_batch,
            "samples_per_rank": [int(r[0]) for r in rows],
            "weights_checksum_per_rank": [r[1] for r in rows],
        }
        if len(set(record["weights_checksum_per_rank"])) > 1:
            log.warning(
                "the ranks end with different weights (checksums %s): were the gradients synchronised?",
                record["weights_checksum_per_rank"],
            )
        if acc.is_main_process:
            atomic_write_text(self.out_dir / "world.json", json.dumps(record, indent=2))
        return record

    def _mean_over_ranks(self, values: dict[str, float]) -> dict[str, float]:
        """The mean of each logged value over the processes (every rank calls this at the same steps)."""
        acc = self.accelerator
        if acc.num_processes == 1:
            return values
        names = sorted(values)
        t = acc.reduce(torch.tensor([values[k] for k in names], dtype=torch.float64, device=acc.device), "mean")
        return dict(zip(names, t.tolist()))

    def _plot(self) -> None:
        """Redraw ``learning_curves.png`` from the log (main process; a plotting failure never stops training)."""
        log_file = self.out_dir / "train_log.jsonl"
        if not (self.accelerator.is_main_process and log_file.is_file()):
            return
        from amplify_wm.training.curves import plot_learning_curves

        try:
            plot_learning_curves(
                log_file,
                self.out_dir / "learning_curves.png",
                title=f"{self.raw_model.model_type} - {self.out_dir.name}",
            )
        except (ImportError, OSError, ValueError) as err:  # e.g. matplotlib missing: the run matters more
            log.warning("learning curves not drawn: %s", err)

    def _check_finite(self, loss: torch.Tensor) -> None:
        ok = torch.isfinite(loss.detach()).float()
        if self.accelerator.num_processes > 1:  # every rank must stop together, or DDP hangs
            ok = self.accelerator.reduce(ok, reduction="sum") == self.accelerator.num_processes
        if not bool(ok):
            last = latest_checkpoint(self.out_dir)
            raise NonFiniteLoss(
                f"non-finite loss at step {self.step + 1}; nothing was saved for this step"
                + (f"; the newest good checkpoint is {last}" if last else "")
                + " (lower train.lr, enable clipping, or check the data for NaNs)"
            )

    def _log(self, record: dict, split: str) -> None:
        acc = self.accelerator
        step = record["step"]
        if self.cfg.tracker != "none":
            acc.log({f"{split}/{k}": v for k, v in record.items() if k != "step"}, step=step)
        if acc.is_main_process:
            with open(self.out_dir / "train_log.jsonl", "a") as f:
                f.write(json.dumps({"split": split, **record}) + "\n")

    @torch.no_grad()
    def evaluate(self) -> dict[str, float]:
        """Mean of the model's metrics over the validation samples, each scored once across processes.

        The samples: all of them, or with ``eval_batches`` that many batches per process of samples
        spread evenly over the whole split (every held-out episode, not the first few in index
        order). Rank r scores every world-th of them (no sample dropped, none twice); batch metrics
        are weighted by batch size and summed over ranks, so the result is the mean over samples.
        Random draws inside the model (a diffusion model's timesteps and noise) start from
        ``VALIDATION_SEED`` (+ rank) at every evaluation: two models scored on the same split see
        the same samples, timesteps and noise, and the training streams are left untouched.
        """
        acc, cfg = self.accelerator, self.cfg
        model = self.raw_model
        if self.ema is not None:  # evaluate the weights that will be shipped
            self.ema.store(model.parameters())
            self.ema.copy_to(model.parameters())
        was_training = model.training
        model.eval()
        total = len(self.val_set)
        loader = torch.utils.data.DataLoader(
            self.val_set,
            batch_size=cfg.batch_size,
            sampler=self._validation_samples(),
            drop_last=False,
            num_workers=0,
            collate_fn=self.collate_fn,
        )
        with _rng_untouched(acc.device):
            torch.manual_seed(VALIDATION_SEED + acc.process_index)  # the same draws for every model, every time
            sums, weights, n = self._metric_sums(model, loader)
        model.train(was_training)
        if self.ema is not None:
            self.ema.restore(model.parameters())
        names = sorted(sums)
        # One collective for all metrics, their weights and the count: the sums over every rank's samples.
        totals = acc.reduce(
            torch.stack(
                [sums[k] for k in names]
                + [weights[k] for k in names]
                + [torch.tensor(float(n), dtype=torch.float64, device=acc.device)]
            ),
            "sum",
        )
        scored = int(totals[-1])
        log.info(
            "validation at step %d: scored %d of %d samples%s",
            self.step,
            scored,
            total,
            "" if scored == total else f" (eval_batches={cfg.eval_batches} per process)",
        )
        k = len(names)
        means = {
            name: (float(totals[i]) / float(totals[k + i]) if float(totals[k + i]) > 0 else float("nan"))
            for i, name in enumerate(names)
        }
        return {**means, "samples": scored}

    def _validation_samples(self) -> list[int]:
        """This rank's validation samples: all of them, or ``eval_batches`` batches per process spread
        evenly over the split; rank r takes every world-th one."""
        acc, cfg = self.accelerator, self.cfg
        total = len(self.val_set)
        chosen = np.arange(total)
        if cfg.eval_batches is not None and cfg.eval_batches * cfg.batch_size * acc.num_processes < total:
            chosen = np.unique(
                np.round(np.linspace(0, total - 1, cfg.eval_batches * cfg.batch_size * acc.num_processes))
            )
        return chosen[acc.process_index :: acc.num_processes].astype(int).tolist()

    def _metric_sums(self, model, loader) -> tuple[dict, dict, int]:
        """Per metric, the weighted sum and the weight over this rank's batches, and the sample count.
        A metric is weighted by the batch size, or by the weight the model gives it in
        ``metrics["_weights"]`` (e.g. the number of moving point-steps it averages over; 0 = absent)."""
        acc, cfg = self.accelerator, self.cfg
        sums: dict[str, torch.Tensor] = {}
        weights: dict[str, torch.Tensor] = {}
        n = 0
        for i, batch in enumerate(loader):
            if cfg.eval_batches is not None and i >= cfg.eval_batches:
                break
            b = _batch_len(batch)
            with acc.autocast():
                loss, metrics = model(to_device(batch, acc.device))
            own = metrics.pop("_weights", {})
            for k, v in {"loss": loss, **metrics}.items():
                w = torch.as_tensor(float(own.get(k, b)), dtype=torch.float64, device=acc.device)
                v = torch.as_tensor(v, dtype=torch.float64, device=acc.device)
                sums[k] = sums.get(k, 0.0) + (v * w if w > 0 else 0.0 * w)  # a NaN of weight 0 counts nothing
                weights[k] = weights.get(k, 0.0) + w
            n += b
        return sums, weights, n

    # ------------------------------------------------------------------ checkpoints
    def _remove_partials(self) -> None:
        for p in [self.out_dir / "checkpoints", self.out_dir]:
            if p.is_dir():
                for stale in p.glob(".*.partial"):
                    shutil.rmtree(stale, ignore_errors=True)

    def _ema_weights(self) -> dict[str, torch.Tensor] | None:
        if self.ema is None:
            return None
        names = [n for n, p in self.raw_model.named_parameters()]
        state = dict(self.raw_model.state_dict())
        state.update({n: s.detach() for n, s in zip(names, self.ema.shadow_params)})
        return state

    def _save_model(self, directory: Path) -> None:
        if self.accelerator.is_main_process:
            self.raw_model.save_pretrained(
                directory,
                state_dict=self._ema_weights(),
                extra={**self.model_extra, "ema": self.ema is not None, "step": self.step},
            )

    def save_checkpoint(self) -> Path:
        """``checkpoints/step_N`` written atomically; the oldest beyond ``keep_checkpoints`` removed."""
        acc = self.accelerator
        root = self.out_dir / "checkpoints"
        final = root / f"step_{self.step:06d}"
        tmp = root / f".{final.name}.partial"
        if acc.is_main_process:
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir(parents=True)
        acc.wait_for_everyone()
        acc.save_state(str(tmp / "state"), safe_serialization=True)
        acc.wait_for_everyone()  # every rank has written its RNG state before the folder is renamed
        if acc.is_main_process:
            self._save_model(tmp / "model")
            state = {
                "step": self.step,
                "scheduler": self.scheduler.state_dict(),
                "run_config": self.run_config,
                "model_type": self.raw_model.model_type,
                "time_s": self.time_s,
                "cpu_s": self.cpu_s,
            }
            if self.ema is not None:
                save_file(
                    {f"{i}": p.detach().contiguous().cpu() for i, p in enumerate(self.ema.shadow_params)},
                    tmp / "ema.safetensors",
                )
                state["ema"] = {"optimization_step": self.ema.optimization_step, "decay": self.ema.decay}
            (tmp / "trainer_state.json").write_text(json.dumps(state, indent=2, default=str))
            commit_dir(tmp, final)
            old = sorted(p for p in root.iterdir() if STEP_DIR.match(p.name))[: -self.cfg.keep_checkpoints]
            for p in old:
                shutil.rmtree(p, ignore_errors=True)
        acc.wait_for_everyone()
        return final

    def _resume(self) -> None:
        acc = self.accelerator
        ckpt = latest_checkpoint(self.out_dir)
        if ckpt is None:
            log.warning("resume: no checkpoint under %s/checkpoints; starting from scratch", self.out_dir)
            return
        state_file = ckpt / "trainer_state.json"
        if not state_file.is_file():
            raise CheckpointError(f"{ckpt}: no trainer_state.json; not a training checkpoint")
        state = json.loads(state_file.read_text())
        if state.get("model_type") != self.raw_model.model_type:
            raise CheckpointError(
                f"{ckpt} is a checkpoint of a {state.get('model_type')!r} model, "
                f"this run trains a {self.raw_model.model_type!r} model"
            )
        saved_model_cfg = state.get("run_config", {}).get("model")
        if saved_model_cfg is not None and "model" in self.run_config:
            diff = config_diff(saved_model_cfg, self.run_config["model"])
            if diff:
                raise CheckpointError(f"{ckpt} was trained with another model config: {'; '.join(diff)}")
        acc.load_state(str(ckpt / "state"))
        self.scheduler.load_state_dict(state["scheduler"])
        if self.ema is not None:
            if not (ckpt / "ema.safetensors").is_file():
                raise CheckpointError(f"{ckpt} has no EMA weights but train.ema is on")
            shadow = load_file(ckpt / "ema.safetensors", device=str(acc.device))
            for i, p in enumerate(self.ema.shadow_params):
                p.data.copy_(shadow[f"{i}"])
            self.ema.optimization_step = state["ema"]["optimization_step"]
        self.step = int(state["step"])
        self.time_s, self.cpu_s = float(state.get("time_s", 0.0)), float(state.get("cpu_s", 0.0))
        if acc.is_main_process:  # the log must not hold lines from beyond the resumed step
            log_file = self.out_dir / "train_log.jsonl"
            if log_file.is_file():
                lines = [ln for ln in log_file.read_text().splitlines() if ln and json.loads(ln)["step"] <= self.step]
                log_file.write_text("".join(ln + "\n" for ln in lines))
        log.info("resumed from %s (step %d)", ckpt, self.step)


def seed_everything(seed: int) -> None:
    """Python, numpy and torch RNGs (call before building the model, so weights are seeded too)."""
    set_seed(seed)
