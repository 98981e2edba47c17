"""Control branch of AMPLIFY (inverse dynamics). Imports from ``amplify_wm``, never the reverse.

The public names below are imported on first use, so ``import policy`` (which the ``amplify-wm``
command line does for every command) stays light::

    from policy import AmplifyPolicy
    pol = AmplifyPolicy.from_pretrained("runs/policy/amplify")   # a bundle: `amplify-wm bundle policy`
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

_EXPORTS = {
    # the policy at run time (policy.runtime) and its bundle directory (policy.bundle)
    "AmplifyPolicy": "policy.runtime",
    "save_bundle": "policy.bundle",
    "read_bundle": "policy.bundle",
    # how chunks become actions: ACT's temporal ensembling or open-loop chunks (policy.ensemble)
    "ExecutionConfig": "policy.ensemble",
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
