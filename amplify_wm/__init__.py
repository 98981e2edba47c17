"""amplify-wm: AMPLIFY latent motion world model (keypoint tracks, motion tokens, dynamics).

The public names below are imported on first use, so ``import amplify_wm`` stays light::

    from amplify_wm import ForwardModel, MotionTokenizer, track_metrics
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    # models (one file each)
    "MotionTokenizer": "amplify_wm.models.tokenizer",
    "TokenizerConfig": "amplify_wm.models.tokenizer",
    "ForwardModel": "amplify_wm.models.forward",
    "ForwardConfig": "amplify_wm.models.forward",
    "TrackRegressor": "amplify_wm.models.forward",
    # data and tracks
    "open_reader": "amplify_wm.data.sources",
    "read_tracks": "amplify_wm.tracks.io",
    "draw_tracks": "amplify_wm.tracks.viz",
    "plan_tracks": "amplify_wm.planning",
    # metrics (paper Table 1)
    "track_metrics": "amplify_wm.metrics",
    "moving_points": "amplify_wm.metrics",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
