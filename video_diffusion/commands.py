"""The video branch's ``amplify-wm`` commands (found through the ``amplify_wm.commands`` entry point).

``COMMANDS`` maps command words to their config class; ``dispatch`` runs one. The heavy modules
(diffusers, the models) are imported inside ``dispatch``, so ``amplify-wm --help`` stays fast.

    amplify-wm train video --config configs/video/tiny.yaml [--resume] [--key value ...]
    amplify-wm generate    --checkpoint runs/video/tiny --forward runs/forward/experiments \\
                           --image first.png --prompt "open the door" --out clip.mp4 [--segments 2] [--tracks true]
    amplify-wm eval video  --checkpoint runs/video/tiny --baseline runs/video/tiny_text --forward F
"""

from __future__ import annotations

from video_diffusion.evaluate import EvalVideoConfig
from video_diffusion.generate import GenerateConfig
from video_diffusion.train import TrainVideoConfig

COMMANDS: dict[tuple[str, ...], type] = {
    ("train", "video"): TrainVideoConfig,
    ("generate",): GenerateConfig,
    ("eval", "video"): EvalVideoConfig,
}


def dispatch(cmd: tuple[str, ...], cfg):
    if cmd == ("train", "video"):
        from video_diffusion.train import train_video

        return train_video(cfg)
    if cmd == ("generate",):
        from video_diffusion.generate import generate

        return generate(cfg)
    if cmd == ("eval", "video"):
        from video_diffusion.evaluate import eval_video

        return eval_video(cfg)
    raise KeyError(f"video_diffusion has no command {' '.join(cmd)!r}")


# The main job (`amplify-wm run`) runs this branch's part when its config names it (branches.video).
MAIN_JOB_NAME = "video"


def main_job_config(spec: dict):
    """``branches.video`` of the main job, checked (an unknown key is an error)."""
    from amplify_wm.config import build_config
    from video_diffusion.main_job import MainVideoConfig

    return build_config(MainVideoConfig, spec, "branches.video.")


def main_job(cfg, ctx):
    from video_diffusion.main_job import main_job as run

    return run(cfg, ctx)
