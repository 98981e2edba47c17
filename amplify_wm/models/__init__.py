"""The world model's networks, one file each: the motion tokenizer (``tokenizer``), the forward model
and the track regressor (``forward``), the image and text encoders (``encoders``), FSQ (``fsq``) and
the transformer layers they share (``layers``). Each is a ``PretrainedModel`` (``amplify_wm.pretrained``)."""
