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
