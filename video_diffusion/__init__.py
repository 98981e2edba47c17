"""Motion-conditioned video diffusion branch (AVDC-style). Imports from ``amplify_wm``, never the reverse.

The public names below are imported on first use, so ``import video_diffusion`` stays light::

    from video_diffusion import VideoPipeline, GenerateConfig, generate, psnr, ssim, lpips_or_reason
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

_EXPORTS = {  # module -> the public names it defines
    "video_diffusion.model": ("VideoDiffusion", "VideoDiffusionConfig"),
    "video_diffusion.pipeline": ("VideoPipeline", "VideoPipelineOutput", "load_video_model"),
    "video_diffusion.adherence": ("clip_tracks", "adherence"),
    "video_diffusion.train": ("TrainVideoConfig", "train_video"),
    "video_diffusion.generate": ("GenerateConfig", "generate"),
    "video_diffusion.evaluate": ("EvalVideoConfig", "eval_video"),
    "video_diffusion.metrics": ("psnr", "ssim", "sharpness", "LPIPS", "lpips_or_reason"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS, globals())
