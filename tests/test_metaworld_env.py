"""``MetaWorldEnv`` makes its task's environment directly (``make_task_env``), not through
``gym.make("Meta-World/MT1")``, which builds a 50-goal benchmark first. The episodes must not
change: every dataset and evaluation seed means what it meant."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from amplify_wm.sim.metaworld_env import MetaWorldEnv


def _mt1_env(task: str, seed: int):
    """The earlier construction, as the reference: MT1's environment, one wrapper reset."""
    import gymnasium as gym
    import metaworld  # noqa: F401  (registers the Meta-World/ namespace)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("Meta-World/MT1", env_name=f"{task}-v3", seed=seed)
        env.reset(seed=seed)
    return env


@pytest.mark.parametrize("task", ["door-open", "basketball", "assembly"])
def test_direct_environments_give_mt1s_episodes_step_for_step(task):
    env = MetaWorldEnv(task, image_size=(32, 32), seed=3)
    reference = MetaWorldEnv.__new__(MetaWorldEnv)  # the same episode logic on MT1's environment
    reference.__dict__.update(env.__dict__)
    reference.env = _mt1_env(task, 3)
    reference.model, reference.data = reference.env.unwrapped.model, reference.env.unwrapped.data
    try:
        assert env.max_env_steps == 500
        for seed in (900001, 900002):
            ours, theirs = env.reset(seed), reference.reset(seed)
            np.testing.assert_array_equal(ours, theirs)
            assert np.any(ours[36:39] != 0)  # the goal is observable, as in MT1
            for _ in range(40):
                action = env.expert_action()
                np.testing.assert_array_equal(action, reference.expert_action())
                (o1, s1, d1), (o2, s2, d2) = env.step(action), reference.step(action)
                np.testing.assert_array_equal(o1, o2)
                assert (s1, d1) == (s2, d2)
        different = env.reset(900003)
        assert not np.array_equal(different, theirs)  # seeds still matter
    finally:
        env.close()
        reference.env.close()


def test_every_v3_task_has_its_own_instruction():
    """The forward model tells tasks apart by their text alone: a many-task dataset needs one
    instruction per task, and no two tasks may share one."""
    from amplify_wm.sim.metaworld_env import INSTRUCTIONS, available_tasks, instruction_for

    tasks = available_tasks()
    assert len(tasks) == 50
    assert sorted(INSTRUCTIONS) == tasks
    texts = [instruction_for(t) for t in tasks]
    assert len(set(texts)) == len(texts)
    assert instruction_for("door-open") == "open the door"  # the experiments dataset's, unchanged
    assert instruction_for("not-a-task") == "not a task"


def _own_renderer(env: MetaWorldEnv):
    """A renderer of the environment's own, as before shared contexts: MuJoCo's 4096 px shadow map."""
    import mujoco

    saved = env.model.vis.quality.shadowsize
    env.model.vis.quality.shadowsize = 4096
    try:
        return mujoco.Renderer(env.model, *env.image_size)
    finally:
        env.model.vis.quality.shadowsize = saved


def test_environments_of_a_task_share_a_render_context_and_render_as_their_own():
    """A batched rollout holds many environments per worker; those of one task share one render
    context (memory), yet every RGB, depth and segmentation pixel is what a renderer of the
    environment's own draws, for two episodes of one task stepped side by side (button-press
    moves its box in the model at reset, which the shared context must not carry over)."""
    from amplify_wm.sim import render
    from amplify_wm.sim.render import depth_and_bodies

    cams = ("corner", "corner2", "topview")
    before = len(render._CONTEXTS)
    envs = [
        MetaWorldEnv(task, cameras=cams, image_size=(48, 64), seed=s)
        for task, s in (("button-press", 1), ("button-press", 2), ("door-open", 1))
    ]
    own = [_own_renderer(e) for e in envs]
    try:
        assert len(render._CONTEXTS) == before + 2  # one per task
        assert envs[0].renderer._mjr_context is envs[1].renderer._mjr_context
        assert envs[0].renderer._mjr_context is not envs[2].renderer._mjr_context
        for k, e in enumerate(envs):
            e.reset(900010 + k)
        images = []
        for _ in range(12):
            for e, r in zip(envs, own):
                e.step(e.expert_action())
                for cam in cams:
                    rgb = e.render_rgb(cam)
                    r.update_scene(e.data, camera=cam, scene_option=e.scene_option)
                    ref = r.render()
                    depth, body = depth_and_bodies(r, e.model, e.data, cam, e.scene_option)
                    if e.camera_flipped(cam):
                        ref, depth, body = ref[::-1, ::-1], depth[::-1, ::-1], body[::-1, ::-1]
                    np.testing.assert_array_equal(rgb, ref)
                    ours_depth, ours_body = e.render_depth_segmentation(cam)
                    np.testing.assert_array_equal(ours_depth, depth)
                    np.testing.assert_array_equal(ours_body, body)
                    images.append(rgb)
        assert not np.array_equal(envs[0].render_rgb("corner"), envs[1].render_rgb("corner"))  # two episodes
        assert np.std(np.stack(images)) > 10  # scenes, not blank frames
    finally:
        for e, r in zip(envs, own):
            e.close()
            r.close()
    assert len(render._CONTEXTS) == before  # freed with the last environment of its task
