"""Motion-conditioned video diffusion branch (AVDC-style). Imports from ``amplify_wm``, never the reverse.

The public names below are imported on first use, so ``import video_diffusion`` stays light::

    from video_diffusion import VideoPipeline, GenerateConfig, generate, psnr, ssim, lpips_or_reason
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

_EXPORTS = {
    # the model (video_diffusion.model)
    "VideoDiffusion": "video_diffusion.model",
    "VideoDiffusionConfig": "video_diffusion.model",
    # the in-memory pipeline (video_diffusion.pipeline)
    "VideoPipeline": "video_diffusion.pipeline",
    "VideoPipelineOutput": "video_diffusion.pipeline",
    # motion adherence (video_diffusion.adherence)
    "clip_tracks": "video_diffusion.adherence",
    "adherence": "video_diffusion.adherence",
    "load_video_model": "video_diffusion.pipeline",
    # the commands as library functions, one module each
    "TrainVideoConfig": "video_diffusion.train",
    "train_video": "video_diffusion.train",
    "GenerateConfig": "video_diffusion.generate",
    "generate": "video_diffusion.generate",
    "EvalVideoConfig": "video_diffusion.evaluate",
    "eval_video": "video_diffusion.evaluate",
    # metrics (video_diffusion.metrics)
    "psnr": "video_diffusion.metrics",
    "ssim": "video_diffusion.metrics",
    "sharpness": "video_diffusion.metrics",
    "LPIPS": "video_diffusion.metrics",
    "lpips_or_reason": "video_diffusion.metrics",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
