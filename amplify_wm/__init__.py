"""amplify-wm: AMPLIFY latent motion world model (keypoint tracks, motion tokens, dynamics).

The public names below are imported on first use, so ``import amplify_wm`` stays light::

    from amplify_wm import ForwardModel, MotionTokenizer, track_metrics
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {  # module -> the public names it defines
    "amplify_wm.models.tokenizer": ("MotionTokenizer", "TokenizerConfig"),
    "amplify_wm.models.forward": ("ForwardModel", "ForwardConfig", "TrackRegressor"),
    "amplify_wm.data.sources": ("open_reader",),
    "amplify_wm.tracks.io": ("read_tracks",),
    "amplify_wm.tracks.viz": ("draw_tracks",),
    "amplify_wm.planning": ("plan_tracks",),
    "amplify_wm.metrics": ("track_metrics", "moving_points"),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS, globals())
