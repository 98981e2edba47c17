"""What one closed-loop episode is: the ``EpisodeSpec`` the rollout loop (``policy.rollouts``) runs
and each simulator's episode (Meta-World there, LIBERO in ``policy.libero_eval``) is made from.

It sits below both, so that a simulator module builds its specs without importing the rollout loop.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class EpisodeSpec:
    """One episode to roll out."""

    suite: str  # metaworld | libero
    task: str
    cameras: tuple[str, ...]  # simulator cameras to render
    obs_names: tuple[str, ...]  # the names the policy sees them under (same length as cameras)
    seed: int  # Meta-World: the episode seed; LIBERO: the init-state index
    image_size: tuple[int, int] = (128, 128)
    frame_stride: int = 4  # simulator steps per control step (each action held this long)
    max_env_steps: int = 500  # simulator steps per episode
    expert: bool = False  # also report the scripted expert's action in each observation
    extra: tuple = ()  # simulator-specific settings as (key, value) pairs (hashable)
    # Render the cameras each step. The scripted expert reads no images: its episodes outside the
    # video skip rendering and carry black frames (Meta-World; LIBERO's env renders regardless).
    render: bool = True
