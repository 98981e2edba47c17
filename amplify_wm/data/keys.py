"""Named keys of the episode dictionaries every reader yields.

Shape legend: t - time (frames), h - track horizon, n - points, d - proprio dim, a - action dim.

An episode is a ``dict`` with:

- ``IMAGES``:      ``{view: (t H W 3) uint8}``, upright RGB.
- ``PROPRIO``:     ``(t d) float32`` or absent for action-free video.
- ``ACTIONS``:     ``(t a) float32`` or absent for action-free video.
- ``INSTRUCTION``: ``str``, the language instruction.
- ``EPISODE_ID``:  ``EpisodeRef``, where the episode came from.
- ``FPS``:         ``float``, frames per second of the stored frames.
- ``SIM`` (``load(ref, with_sim=True)``, our recorders' files only): the simulator state the
  ``sim`` tracker reads (``amplify_wm.data.hdf5.write_sim_group``).
- ``TRACKS`` / ``VIS`` (when loaded with tracks): ``{view: (t h n 2) float32}`` normalised
  (row, col) in [-1, 1] and ``{view: (t h n) bool}``.

A training window (``WindowDataset``) reuses ``PROPRIO`` for the state at its first frame
``(d,)``, ``ACTIONS`` for the chunk from that frame on ``(k a)`` (k = action chunk), and adds
``ACTION_MASK`` ``(k,) bool``: False for the steps past the episode's end (their actions are 0).
"""

IMAGES = "images"
PROPRIO = "proprio"
ACTIONS = "actions"
INSTRUCTION = "instruction"
EPISODE_ID = "episode_id"
FPS = "fps"
TRACKS = "tracks"
VIS = "vis"
ACTION_MASK = "action_mask"
SIM = "sim"
