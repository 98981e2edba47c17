"""Whole-episode video generation by chained segments, scored against the real episode.

Shape legend: b - episodes in a batch, f - generated frames per segment, h w - model frame size,
H W - stored frame size, q - motion codes.

Each held-out episode (one camera) starts from its real first frame. Segment k renders ``f`` frames
from the current frame; the next segment starts from the last generated frame, through the same
``VideoPipeline.rollout`` as ``amplify-wm generate --segments``, so errors compound as they would for
a user (the video model gets that frame in float at its size, the forward model as uint8 at the data's). With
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
from amplify_wm.models.forward import TEXT_EMB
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
    """The true codes each segment of an episode stands for (the pipeline plans the predicted ones)."""

    def __init__(self, clips, cfg, device, donor_of: dict[int, int]):
        self.clips, self.cfg, self.device, self.donor_of = clips, cfg, device, donor_of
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

    def codes(self, cond: str, k: int, samples: list[int], *_) -> torch.Tensor:
        if cond == "shuffled_tokens":
            return self.true([self.donor_of[i] for i in samples], k)
        return self.true(samples, k)


def _chain(
    pipe,
    cond: str,
    plans: _Plans,
    items: list,
    idx: list[int],
    starts: list[list[int]],
    text: dict,
    text_emb,
    cfg,
    s: int,
    b0: int,
    device,
) -> list:
    """One condition's chained segments for a batch of episodes (``VideoPipeline.rollout``).

    Returns per episode its list of (f 3 h w) segments in [0, 1]; for ``predicted_tokens`` one more
    entry, (matching codes, codes) against the true codes of the same segments.
    """
    first = torch.stack([it[VIDEO][0] for it in items]).to(device)  # (b 3 h w): the real first frames
    plan_frames = np.stack([it[keys.IMAGES][0].numpy() for it in items])  # (b H W 3) uint8
    codes = None
    if cond in ("true_tokens", "shuffled_tokens"):

        def codes(k, live):
            return plans.codes(cond, k, [idx[j] for j in live], None, None)

    segs, log_ = pipe.rollout(
        first,
        plan_frames if cond == "predicted_tokens" else None,
        text,
        text_emb,
        [len(st) for st in starts],
        codes=codes,
        sampler=cfg.sampler,
        steps=cfg.steps,
        guidance=cfg.guidance,
        eta=cfg.eta,
        generator=lambda k: torch.Generator().manual_seed((cfg.seed + s) * 1_000_003 + b0 * 1009 + k),
        plan_generator=lambda k: torch.Generator(device=device).manual_seed(cfg.seed + 7919 * k),
        temperature=cfg.temperature,
    )  # same noise for all conditions
    out = [[(seg.cpu() + 1) / 2 for seg in per] for per in segs]
    if cond == "predicted_tokens":
        hits = count = 0.0
        for k, step in enumerate(log_):
            true = plans.true([idx[j] for j in step["live"]], k)
            hits, count = hits + float((step["codes"] == true).sum()), count + true.numel()
        out.append((hits, count))
    return out


def _as_gif_frames(first: torch.Tensor, segments: list[torch.Tensor]) -> np.ndarray:
    """(3 h w) in [-1, 1] first frame + segments of (f 3 h w) in [0, 1] -> (1+F h w 3) uint8."""
    return np.concatenate([to_uint8(first[None])] + [to_uint8(seg * 2 - 1) for seg in segments])


@torch.no_grad()
def chain_episodes(
    clips, chosen: list[int], pipes: dict, cfg, device, donor_of: dict[int, int], lpips_metric=None
) -> dict:
    """Every chosen episode under every condition and seed: per-sample and per-segment scores, GIF frames.

    ``pipes``: condition -> the ``VideoPipeline`` that renders it (absent = not evaluated);
    ``donor_of[sample]``: the sample whose true codes shuffled_tokens gives it.
    """
    plans = _Plans(clips, cfg, device, donor_of)
    active = [c for c in EPISODE_CONDITIONS if c == "copy_first_frame" or c in pipes]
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
        text = {
            TEXT_TOKENS: torch.stack([it[TEXT_TOKENS] for it in items]).to(device),
            TEXT_MASK: torch.stack([it[TEXT_MASK] for it in items]).to(device),
        }
        text_emb = torch.stack([it[TEXT_EMB] for it in items]).to(device) if TEXT_EMB in items[0] else None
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
                    generated = _chain(pipes[cond], cond, plans, items, idx, starts, text, text_emb, cfg, s, b0, device)
                    if cond == "predicted_tokens" and s == 0:
                        h, c = generated.pop()
                        hits, count = hits + h, count + c
                # 3. Scores: the whole episode, and each segment.
                _score_chains(generated, reals, scores[cond], per_segment[cond], lpips_metric)
                if s == 0 and b0 == 0:
                    gif[cond] = _as_gif_frames(items[0][VIDEO][0], generated[0])
                    gif.setdefault("real", _as_gif_frames(items[0][VIDEO][0], reals[0]))
        log.info("eval video (episodes): %d / %d episodes", min(b0 + cfg.batch_size, len(chosen)), len(chosen))
    return {
        "scores": scores,
        "per_segment": per_segment,
        "tasks": tasks,
        "active": active,
        "frames_scored": frames_scored,
        "segments": segments_run,
        "token_accuracy": hits / count if count else None,
        "gif": gif,
    }


def _score_chains(generated: list, reals: list, scores: dict, per_segment: dict, lpips_metric) -> None:
    """Each episode's chained segments against the real ones: whole-episode scores into ``scores``,
    each segment's PSNR into ``per_segment[k]``."""
    for gen, real_segments in zip(generated, reals):
        pred, real = torch.cat(gen)[None], torch.cat(real_segments)[None]  # (1 F 3 h w)
        for m, v in clip_scores(pred, real, lpips_metric).items():
            scores[m] += v
        for k, (p, r) in enumerate(zip(gen, real_segments)):
            per_segment.setdefault(k, []).append(float(psnr(p[None], r[None])[0]))


def episode_result(chained: dict, chosen: list[int], cfg, started: float) -> dict:
    """Means with standard errors, per task and per segment, and every condition paired against copy and text only."""
    scores, tasks = chained["scores"], chained["tasks"]
    copy = scores["copy_first_frame"]
    result = {
        "episodes": len(chosen),
        "seeds": cfg.seeds,
        "samples_per_condition": len(chosen) * cfg.seeds,
        "segments_per_episode": float(np.mean(chained["segments"])),
        "frames_scored_per_episode": float(np.mean(chained["frames_scored"])),
        "predicted_token_accuracy": chained["token_accuracy"],
    }
    for cond in chained["active"]:
        r = result[cond] = summary(scores[cond])
        r["per_task"] = {
            t: summary({k: [v for v, tt in zip(vals, tasks) if tt == t] for k, vals in scores[cond].items()})
            for t in sorted(set(tasks))
        }
        r["per_segment_psnr"] = {str(k): float(np.mean(v)) for k, v in sorted(chained["per_segment"][cond].items())}
        r["psnr_per_sample"] = scores[cond][
            "psnr"
        ]  # per batch, seed, episode (as tasks): pairs runs on the same episodes
        if cond != "copy_first_frame":
            result[f"{cond}_minus_copy_first_frame"] = summary(
                {k: (np.asarray(scores[cond][k]) - np.asarray(copy[k])).tolist() for k in ("psnr", "ssim")}
            )
        if cond not in ("copy_first_frame", "text_only") and "text_only" in scores:
            result[f"{cond}_minus_text_only"] = summary(
                {
                    k: (np.asarray(scores[cond][k]) - np.asarray(scores["text_only"][k])).tolist()
                    for k in ("psnr", "ssim")
                }
            )
    result["wall_s"] = round(time.perf_counter() - started, 1)
    return result
