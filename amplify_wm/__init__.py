"""amplify-wm: AMPLIFY latent motion world model (keypoint tracks, motion tokens, dynamics)."""

__version__ = "0.1.0"
