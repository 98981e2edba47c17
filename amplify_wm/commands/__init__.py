"""Stage commands: train and evaluate each model (wired into the CLI by ``amplify_wm.cli``)."""
