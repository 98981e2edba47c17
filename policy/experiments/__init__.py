"""``amplify-wm experiment policy``: the paper's data splits as experiments, one config each.

An experiment lists its runs. A run is one policy: which forward model it plans with (an existing
one, or one trained here with data overrides; none for behaviour cloning), which inverse model
it trains (a ``train inverse`` preset and overrides), and every run of the experiment is then
evaluated in the *same* evaluation config, on the same seeds, beside the scripted expert.

    amplify-wm experiment policy --config configs/experiments/in_distribution.yaml
    amplify-wm experiment policy --config configs/experiments/few_shot.yaml
    amplify-wm experiment policy --config configs/experiments/zero_shot.yaml
    amplify-wm experiment policy --config configs/experiments/video_scaling.yaml

Procedure (``run_experiment``):

1. Resolve and check everything before anything trains: every stage config (preset <- the
   experiment's shared overrides <- the run's overrides; an unknown key is an error), the split's
   tasks (known to Meta-World, present in the data, held-out disjoint from training), the frozen
   tokenizer and the forward models named by path.
2. Per run, what is missing is trained by the stage functions themselves (``train_forward``,
   ``train_inverse``), then bundled (``save_bundle``) and evaluated (``evaluate_policy``).
3. The scripted expert on the same evaluation config, as the reference row.
4. ``results.json``, ``results.md`` (success per task, mean +- standard error, episodes) and
   ``results.png`` in ``out_dir``.

Skipping and resuming. Each trained stage lives in ``<stages_dir>/<forward|inverse|bundles>/<key>``,
where the key hashes everything its result depends on (the resolved config, minus bookkeeping
such as ``out_dir`` and ``train.num_workers``, and the fingerprints of the frozen models it
reads). A changed config is a new key, hence a new folder: nothing is overwritten, and the same
stage in two experiments (few-shot's AMPLIFY on 2 demos is video scaling's "all videos") is
trained once. A stage folder is complete when its ``stage.json`` holds its key; an incomplete
one is resumed by the stage itself (``train.resume``). A run is complete when
``<out_dir>/runs/<name>.json`` (written atomically after its evaluation) holds the run's key;
a complete run is skipped without loading any model. The evaluation resumes per task on its own
(``evaluate_policy``). Run one experiment at a time per ``stages_dir``.

Modules, by job: ``config`` (the experiment config), ``plan`` (resolve, check and key every
stage), ``run`` (train, bundle, evaluate, skip what is complete), ``table`` and ``plot``.
"""

from __future__ import annotations

from amplify_wm.lazy import lazy_exports

_EXPORTS = {  # module -> the public names it defines
    "policy.experiments.config": ("ExperimentConfig", "ForwardSpec", "RunSpec", "SplitConfig"),
    "policy.experiments.plan": ("plan_experiment", "eval_task_keys", "run_train_tasks"),
    "policy.experiments.run": ("run_experiment",),
    "policy.experiments.table": ("results_table", "short_task_names", "method_differences"),
    "policy.experiments.plot": ("plot_results",),
}

__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS, globals())
