"""`data libero`'s choice of starts, which needs no simulator: the evaluation's init states never
enter training, however many demos are asked for."""

from __future__ import annotations

import pytest

from amplify_wm.config import ConfigError
from policy.libero_data import demo_start


@pytest.mark.parametrize("first_init", [0, 10, 49])
def test_no_attempt_starts_from_an_evaluation_state_or_a_perturbation_of_one(first_init):
    starts = [demo_start(k, first_init, 50) for k in range(500)]  # 25 demos x 20 attempts, say
    assert min(init for init, _ in starts) == first_init
    train = 50 - first_init
    # The training states once each unperturbed, in order, then again perturbed.
    assert starts[:train] == [(first_init + k, False) for k in range(train)]
    assert all(perturbed for _, perturbed in starts[train:])
    assert [init for init, _ in starts[train : 2 * train]] == list(range(first_init, 50))


def test_a_first_init_that_leaves_no_training_state_is_refused():
    with pytest.raises(ConfigError, match="no training init state"):
        demo_start(0, 50, 50)
