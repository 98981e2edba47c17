"""Control branch of AMPLIFY (inverse dynamics). Imports from ``amplify_wm``, never the reverse.

The public names below are imported on first use, so ``import policy`` (which the ``amplify-wm``
command line does for every command) stays light::

    from policy import AmplifyPolicy
    pol = AmplifyPolicy.from_pretrained("runs/policy/amplify")   # a bundle: `amplify-wm bundle policy`
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

_EXPORTS = {
    # the policy and its bundle (policy.policy)
    "AmplifyPolicy": "policy.policy",
    "ExecutionConfig": "policy.policy",
    "save_bundle": "policy.policy",
    "read_bundle": "policy.policy",
    # ACT's temporal ensembling of overlapping action chunks (policy.ensemble)
    "TemporalEnsembler": "policy.ensemble",
    # the inverse dynamics model (policy.inverse)
    "InverseDynamics": "policy.inverse",
    "InverseConfig": "policy.inverse",
    # closed-loop evaluation (policy.episodes, policy.rollouts, policy.evaluate, policy.libero_eval)
    "EpisodeSpec": "policy.episodes",
    "ExpertPolicy": "policy.rollouts",
    "rollout": "policy.rollouts",
    "EvalPolicyConfig": "policy.evaluate",
    "evaluate_policy": "policy.evaluate",
    "episode_seeds": "policy.evaluate",
    "LiberoEvalConfig": "policy.libero_eval",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
