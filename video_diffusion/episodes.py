"""Whole-episode video generation by chained segments, scored against the real episode (issue 18 item 2).

Shape legend: b - episodes in a batch, f - generated frames per segment, h w - model frame size,
H W - stored frame size, q - motion codes.

Each held-out episode (one camera) starts from its real first frame. Segment k renders ``f`` frames
from the current frame; the next segment starts from the last generated frame, exactly as
``amplify-wm generate --segments`` does, so errors compound as they would for a user. With
``clip: window`` a segment spans one motion window (``horizon - 1`` track steps), and segment k's
frames are compared with the real frames at ``15 k + frame_steps(...)[1:]`` (steps past the end
repeat the last frame, as the track files pad it); ``ceil((length - 1) / 15)`` segments cover the
episode. With ``clip: episode`` one segment already spans it.

Conditions, every one from the same noise per seed and segment:
- ``copy_first_frame``: the real first frame repeated (no model);
- ``text_only``: the text-only model, chained;
- ``predicted_tokens``: the forward model plans from each segment's (generated) first frame;
- ``true_tokens``: the true tracks' codes of the real window at each segment's start;
- ``shuffled_tokens`` (``controls``): the true codes of another episode's segment k (its last one
  where it has fewer).
Per episode the score is the mean over every generated frame; ``per_segment`` averages segment k
over the episodes that reach it.
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
import torch

from amplify_wm.data import keys
from amplify_wm.forward import CODES, TEXT_EMB
from video_diffusion.data import resize_uint8
from video_diffusion.metrics import METRICS, clip_scores, psnr, summary
from video_diffusion.model import TEXT_MASK, TEXT_TOKENS, VIDEO, prepare_frames, to_uint8

log = logging.getLogger(__name__)

EPISODE_CONDITIONS = ("copy_first_frame", "text_only", "predicted_tokens", "true_tokens", "shuffled_tokens")


def segment_starts(clip: str, length: int, horizon: int) -> list[int]:
    """The real frame each segment of an episode of ``length`` frames stands for: 0, 15, 30, ... (window clips)."""
    if clip == "episode" or length <= 1:
        return [0]
    step = horizon - 1
    return [k * step for k in range(math.ceil((length - 1) / step))]


def window_lookup(clips) -> dict[tuple[int, int, int], int]:
    """(episode, view slot, start frame) -> sample index of that window in ``clips``."""
    index = clips.windows.index
    return {(int(e), int(v), int(t)): i for i, (e, v, t) in enumerate(index)}


def _real_segment(clips, sample: int, start: int) -> torch.Tensor:
    """(f 3 h w) in [0, 1]: the real frames segment ``start`` is scored against (the model's preprocessing)."""
    raw = clips.raw_frames(sample, start)[1:]
    return (prepare_frames(torch.from_numpy(raw), clips.image_size) + 1) / 2


class _Plans:
    """The codes each token condition gives a segment: planned, true, or another episode's true ones."""

    def __init__(self, clips, forward, cfg, device, donor_of: dict[int, int]):
        self.clips, self.forward, self.cfg, self.device, self.donor_of = clips, forward, cfg, device, donor_of
        self.lookup = window_lookup(clips)

    def starts(self, sample: int) -> list[int]:
        episode = int(self.clips.windows.index[sample, 0])
        return segment_starts(self.clips.clip, int(self.clips.lengths[episode]), self.clips.horizon)

    def true(self, samples: list[int], k: int) -> torch.Tensor:
        """(b' q) the true tracks' codes of each sample's segment k (its last segment where it has fewer)."""
        rows = []
        for sample in samples:
            episode, slot, _ = (int(x) for x in self.clips.windows.index[sample])
            own = self.starts(sample)
            rows.append(self.clips.codes[self.lookup[(episode, slot, own[min(k, len(own) - 1)])]])
        return torch.stack(rows).to(self.device)

    def codes(self, cond: str, k: int, samples: list[int], frames: list[np.ndarray], text_emb: torch.Tensor):
        if cond == "predicted_tokens":  # planned from the segment's first frame, the generated one after segment 0
            images = torch.from_numpy(np.stack(frames))[:, None].to(self.device)  # (b' 1 H W 3)
            gen = torch.Generator(device=self.device).manual_seed(self.cfg.seed + 7919 * k)
            return self.forward.generate({keys.IMAGES: images, TEXT_EMB: text_emb}, temperature=self.cfg.temperature,
                                         generator=gen)  # fmt: skip
        if cond == "shuffled_tokens":
            return self.true([self.donor_of[i] for i in samples], k)
        return self.true(samples, k)


def _as_gif_frames(first: torch.Tensor, segments: list[torch.Tensor]) -> np.ndarray:
    """(3 h w) in [-1, 1] first frame + segments of (f 3 h w) in [0, 1] -> (1+F h w 3) uint8."""
    return np.concatenate([to_uint8(first[None])] + [to_uint8(seg * 2 - 1) for seg in segments])


@torch.no_grad()
def chain_episodes(clips, chosen: list[int], models: dict, forward, cfg, device, donor_of: dict[int, int],
                   frame_size: tuple[int, int], lpips_metric=None) -> dict:  # fmt: skip
    """Every chosen episode under every condition and seed: per-sample and per-segment scores, GIF frames.

    ``models``: condition -> video model (``None`` = absent); ``donor_of[sample]``: the sample whose
    true codes shuffled_tokens gives it.
    """
    plans = _Plans(clips, forward, cfg, device, donor_of)
    active = [c for c in EPISODE_CONDITIONS if c == "copy_first_frame" or models.get(c) is not None]
    scores = {c: {m: [] for m in METRICS} for c in active}
    per_segment = {c: {} for c in active}  # condition -> segment -> PSNRs
    tasks, frames_scored, segments_run, hits, count = [], [], [], 0.0, 0
    gif = {}  # condition -> (1+F h w 3) uint8: the first chosen episode, seed 0
    for b0 in range(0, len(chosen), cfg.batch_size):
        idx = chosen[b0 : b0 + cfg.batch_size]
        # 1. The batch's episodes: their real segments, text, and first frames.
        items = [clips[i] for i in idx]
        starts = [plans.starts(i) for i in idx]
        reals = [[_real_segment(clips, i, t) for t in st] for i, st in zip(idx, starts)]  # per episode, per segment
        text = {TEXT_TOKENS: torch.stack([it[TEXT_TOKENS] for it in items]).to(device),
                TEXT_MASK: torch.stack([it[TEXT_MASK] for it in items]).to(device)}  # fmt: skip
        text_emb = torch.stack([it[TEXT_EMB] for it in items]).to(device) if forward is not None else None
        tasks += [clips.task(i) for i in idx] * cfg.seeds
        frames_scored += [sum(r.shape[0] for r in rs) for rs in reals]
        segments_run += [len(st) for st in starts]
        for s in range(cfg.seeds):
            for cond in active:
                # 2. The chain: segment k starts from segment k-1's last generated frame.
                generated = [[] for _ in idx]  # per episode: (f 3 h w) segments in [0, 1]
                if cond == "copy_first_frame":
                    generated = [[((it[VIDEO][0] + 1) / 2).expand_as(r) for r in rs] for it, rs in zip(items, reals)]
                else:
                    current = [it[keys.IMAGES][0].numpy() for it in items]  # (H W 3) uint8 segment-start frames
                    for k in range(max(len(st) for st in starts)):
                        live = [j for j, st in enumerate(starts) if k < len(st)]
                        samples = [idx[j] for j in live]
                        batch = {name: v[live] for name, v in text.items()}
                        if cond != "text_only":
                            batch[CODES] = plans.codes(cond, k, samples, [current[j] for j in live], text_emb[live])
                            if cond == "predicted_tokens" and s == 0:
                                true = plans.true(samples, k)
                                hits, count = hits + float((batch[CODES] == true).sum()), count + true.numel()
                        first = prepare_frames(torch.from_numpy(np.stack([current[j] for j in live])).to(device),
                                               clips.image_size)  # (b' 3 h w)  # fmt: skip
                        gen = torch.Generator().manual_seed((cfg.seed + s) * 1_000_003 + b0 * 1009 + k)  # same for all
                        out = models[cond].sample(batch, first, cfg.sampler, cfg.steps, cfg.guidance, gen, eta=cfg.eta).cpu()
                        for n, j in enumerate(live):
                            generated[j].append((out[n] + 1) / 2)
                            current[j] = resize_uint8(to_uint8(out[n, -1]), frame_size)
                # 3. Scores: the whole episode, and each segment.
                for j in range(len(idx)):
                    pred, real = torch.cat(generated[j])[None], torch.cat(reals[j])[None]  # (1 F 3 h w)
                    for m, v in clip_scores(pred, real, lpips_metric).items():
                        scores[cond][m] += v
                    for k, (p, r) in enumerate(zip(generated[j], reals[j])):
                        per_segment[cond].setdefault(k, []).append(float(psnr(p[None], r[None])[0]))
                if s == 0 and b0 == 0:
                    gif[cond] = _as_gif_frames(items[0][VIDEO][0], generated[0])
                    gif.setdefault("real", _as_gif_frames(items[0][VIDEO][0], reals[0]))
        log.info("eval video (episodes): %d / %d episodes", min(b0 + cfg.batch_size, len(chosen)), len(chosen))
    return {"scores": scores, "per_segment": per_segment, "tasks": tasks, "active": active,
            "frames_scored": frames_scored, "segments": segments_run,
            "token_accuracy": hits / count if count else None, "gif": gif}  # fmt: skip


def episode_result(chained: dict, chosen: list[int], cfg, started: float) -> dict:
    """Means with standard errors, per task and per segment, and every condition paired against copy and text only."""
    scores, tasks = chained["scores"], chained["tasks"]
    copy = scores["copy_first_frame"]
    result = {"episodes": len(chosen), "seeds": cfg.seeds, "samples_per_condition": len(chosen) * cfg.seeds,
              "segments_per_episode": float(np.mean(chained["segments"])),
              "frames_scored_per_episode": float(np.mean(chained["frames_scored"])),
              "predicted_token_accuracy": chained["token_accuracy"]}  # fmt: skip
    for cond in chained["active"]:
        r = result[cond] = summary(scores[cond])
        r["per_task"] = {t: summary({k: [v for v, tt in zip(vals, tasks) if tt == t] for k, vals in scores[cond].items()})
                         for t in sorted(set(tasks))}  # fmt: skip
        r["per_segment_psnr"] = {str(k): float(np.mean(v)) for k, v in sorted(chained["per_segment"][cond].items())}
        r["psnr_per_sample"] = scores[cond]["psnr"]  # per batch, seed, episode (as tasks): pairs runs on the same episodes
        if cond != "copy_first_frame":
            result[f"{cond}_minus_copy_first_frame"] = summary({k: (np.asarray(scores[cond][k]) - np.asarray(copy[k])).tolist()
                                                                 for k in ("psnr", "ssim")})  # fmt: skip
        if cond not in ("copy_first_frame", "text_only") and "text_only" in scores:
            result[f"{cond}_minus_text_only"] = summary({k: (np.asarray(scores[cond][k]) - np.asarray(scores["text_only"][k])).tolist()
                                                          for k in ("psnr", "ssim")})  # fmt: skip
    result["wall_s"] = round(time.perf_counter() - started, 1)
    return result
