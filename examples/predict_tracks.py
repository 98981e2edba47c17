"""Predict a motion plan from one image and an instruction, and draw it.

    python examples/predict_tracks.py --forward runs/forward/tiny --image frame.png \
        --prompt "press the button" --out plan.png

The forward model predicts motion codes from the image and the instruction; the tokenizer it was
trained on (recorded in the forward model, checked by weight fingerprint) decodes them into
tracks of the 20 x 20 query grid over the next 16 steps. The same functions serve
``amplify-wm predict-tracks``. The image must be RGB at the model's image size (one view).
Prints one JSON line: the codes, the tracks' shape and range, and the drawn image's size.
"""

from __future__ import annotations

import argparse
import json

import torch
from PIL import Image

from amplify_wm import ForwardModel, draw_tracks, plan_tracks
from amplify_wm.config import build_config
from amplify_wm.data.inputs import text_embeddings
from amplify_wm.models.encoders import TextEncoderConfig
from amplify_wm.models.tokenizer import load_tokenizer
from amplify_wm.planning import load_rgb
from amplify_wm.pretrained import read_model_config, resolve_model_dir


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--forward", required=True, help="forward model: run folder or model dir")
    parser.add_argument("--tokenizer", default=None, help="default: the one the forward model records")
    parser.add_argument("--image", required=True, help="RGB PNG/JPEG at the model's image size")
    parser.add_argument("--prompt", required=True)
    parser.add_argument("--out", default="plan.png")
    parser.add_argument("--temperature", type=float, default=0.0, help="0 = greedy (the paper's)")
    parser.add_argument("--scale", type=int, default=3, help="pixel upscaling of the drawing")
    parser.add_argument("--cache_dir", default="runs/cache", help="instruction embeddings are cached here")
    args = parser.parse_args(argv)

    # 1. The forward model, its text encoder (recorded in its config.json) and its tokenizer.
    model_dir = resolve_model_dir(args.forward)
    forward = ForwardModel.from_pretrained(model_dir)
    text_cfg = build_config(TextEncoderConfig, read_model_config(model_dir)["text"])
    tokenizer, _ = load_tokenizer(args.tokenizer or forward.config.tokenizer_path, forward.config.tokenizer_fingerprint)

    # 2. Inputs: the image as the model takes it (other sizes are refused, not resized) and the
    #    instruction's embedding.
    size = tuple(forward.config.cond.image_size)
    image = load_rgb(args.image, size)  # (H W 3) uint8
    text = text_embeddings(text_cfg, [args.prompt], args.cache_dir)[args.prompt]  # (e)

    # 3. Plan: codes (l) and the decoded tracks (t n 2), normalised (row, col) in [-1, 1].
    gen = torch.Generator().manual_seed(0)
    codes, tracks = plan_tracks(forward, tokenizer, image, text, temperature=args.temperature, generator=gen)

    # 4. Draw the tracks on the image.
    drawn = draw_tracks(image, tracks, None, image_size=size, scale=args.scale)  # (H*scale W*scale 3)
    Image.fromarray(drawn).save(args.out)

    result = {
        "prompt": args.prompt,
        "codes": codes.tolist(),
        "tracks_shape": list(tracks.shape),
        "tracks_min": float(tracks.min()),
        "tracks_max": float(tracks.max()),
        "out": args.out,
        "out_size": list(drawn.shape[:2]),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
