"""Shared fixtures: one tiny real Meta-World dataset (recorded once per test session)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

# Mesa's EGL (rendering the fixtures) loads libLLVM; torch importing triton afterwards (at the
# first optimizer) then segfaults. Importing torch's compiler stack first avoids it.
import pytest
import torch._dynamo  # noqa: E402, F401

from amplify_wm.sim.record import MetaWorldDataConfig, generate_dataset


@pytest.fixture(scope="session")
def mw_data(tmp_path_factory):
    """Two tasks x 1 successful episode, cameras corner + corner2, with sim state.
    Returns the folder holding <task>.hdf5. Treat it as read-only: copy before modifying."""
    out = tmp_path_factory.mktemp("mw") / "metaworld"
    cfg = MetaWorldDataConfig(
        out_dir=str(out), tasks=["button-press", "door-open"], episodes=1, cameras=["corner", "corner2"], workers=1
    )
    generate_dataset(cfg)
    return out


@pytest.fixture(scope="session")
def mw_tracks(mw_data, tmp_path_factory):
    """Ground-truth `sim` tracks of `mw_data` (both cameras). Returns the track root
    (<root>/metaworld/<task>_demo/demo_0.hdf5). Read-only, like `mw_data`."""
    from amplify_wm.tracks.preprocess import TracksConfig, run_tracks

    out = tmp_path_factory.mktemp("tracks") / "sim"
    run_tracks(TracksConfig(data=str(mw_data), out_dir=str(out), tracker="sim", workers=1))
    return out
