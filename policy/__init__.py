"""Control branch of AMPLIFY (inverse dynamics). Imports from ``amplify_wm``, never the reverse.

The public names below are imported on first use, so ``import policy`` (which the ``amplify-wm``
command line does for every command) stays light::

    from policy import AmplifyPolicy
    pol = AmplifyPolicy.from_pretrained("runs/policy/amplify")   # a bundle: `amplify-wm bundle policy`
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

_EXPORTS = {  # module -> the public names it defines
    "policy.runtime": ("AmplifyPolicy",),
    "policy.bundle": ("save_bundle", "read_bundle"),
    "policy.ensemble": ("ExecutionConfig", "TemporalEnsembler"),
    "policy.inverse": ("InverseDynamics", "InverseConfig"),
    "policy.episodes": ("EpisodeSpec",),
    "policy.rollouts": ("ExpertPolicy", "rollout"),
    "policy.evaluate": ("EvalPolicyConfig", "evaluate_policy", "episode_seeds"),
    "policy.libero_eval": ("LiberoEvalConfig",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS, globals())
