"""Local-window displacement classes: the targets of AMPLIFY's track-tokenizer decoder.

Shape legend: b - any leading dims, t - time steps (t = 0 included), n - points,
w - window side (odd), c - classes (``w * w``).

The decoder does not regress positions: for every step ``t -> t + 1`` it classifies the pixel
displacement of each point within a ``w x w`` window centred on its current position (AMPLIFY
§3.1, a 15 x 15 window at 128 x 128). Tracks are normalised (row, col) in [-1, 1]; a coordinate
``p`` sits at pixel ``(p + 1) * S / 2`` with ``S = H`` for rows and ``S = W`` for columns.

- ``displacement_classes``: both frames' pixel positions clamped to ``[0, S - 1]`` and rounded
  to integers (round half to even, as ``np.round`` / ``torch.round``), as the reference does, so
  a point on the bottom or right border (normalised 1.0 -> pixel S) counts as pixel S - 1;
  ``d = round(px[t+1]) - round(px[t])`` clamped to
  ``±(w // 2)`` per axis, ``class = (dr + w//2) * w + (dc + w//2)``; zero motion is the centre
  class ``(w * w) // 2``.
- ``classes_to_displacement``: the inverse per step, in normalised units (``pixels * 2 / S``).
- ``classes_to_points``: frame-0 points plus the cumulative displacements (decoding).
- ``logits_to_points``: decoding from the classifier's logits, by one of ``DECODINGS``: the
  argmax class per step (the paper's), the expected displacement under the class distribution,
  or the expected displacement where the argmax says the point moves and zero where it says it
  stays (``expected_moving``).

Every function takes a numpy array or a torch tensor and returns the same kind; torch results
stay on the input's device. Only numpy is imported: a tensor can only exist if torch is loaded.
"""

from __future__ import annotations

import sys
from typing import Any, Literal, get_args

import numpy as np

DEFAULT_IMAGE_SIZE = (128, 128)  # (H, W), AMPLIFY's track resolution
DEFAULT_WINDOW = 15  # AMPLIFY §3.1: 15 x 15 local window -> 225 classes
Decoding = Literal["argmax", "expected", "expected_moving"]  # how logits_to_points decodes
DECODINGS = get_args(Decoding)


def _torch_module():
    return sys.modules.get("torch")


def _is_tensor(x: Any) -> bool:
    torch = _torch_module()
    return torch is not None and isinstance(x, torch.Tensor)


def _check_kind(name: str, x: Any) -> None:
    if not (_is_tensor(x) or isinstance(x, np.ndarray)):
        raise TypeError(f"{name} must be a numpy array or a torch tensor, got {type(x).__name__}")


def _check_window(window: int) -> int:
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 3 or window % 2 == 0:
        raise ValueError(f"window must be an odd int >= 3, got {window!r}")
    return int(window)


def _check_image_size(image_size: tuple[int, int]) -> tuple[int, int]:
    try:
        height, width = image_size
    except (TypeError, ValueError):
        raise ValueError(f"image_size must be (H, W), got {image_size!r}") from None
    if not (height > 0 and width > 0):
        raise ValueError(f"image_size must be (H, W) with positive sides, got {image_size!r}")
    return height, width


def _is_integer_dtype(x: Any) -> bool:
    if isinstance(x, np.ndarray):
        return np.issubdtype(x.dtype, np.integer)
    return not (x.is_floating_point() or x.is_complex() or x.dtype == _torch_module().bool)


def displacement_classes(
    points: Any,  # (b... t n 2) normalised (row, col), numpy or torch
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
    window: int = DEFAULT_WINDOW,
) -> Any:  # (b... t-1 n) int64, same kind as points
    """Per-step displacement class of every point (see the module docstring for the formula).

    Computed in float64 for float64 input and float32 otherwise, so numpy and torch give the
    same classes for the same data.
    """
    _check_kind("points", points)
    window = _check_window(window)
    height, width = _check_image_size(image_size)
    if points.ndim < 3 or points.shape[-1] != 2:
        raise ValueError(f"points must have shape (..., T, N, 2) (row, col), got {tuple(points.shape)}")
    if points.shape[-3] < 2:
        raise ValueError(f"points needs T >= 2 frames along dim -3, got shape {tuple(points.shape)}")
    radius = window // 2

    # 1. Normalised -> pixels clamped to [0, S - 1] (the reference's order), then rounded.
    if _is_tensor(points):
        torch = _torch_module()
        dtype = torch.float64 if points.dtype == torch.float64 else torch.float32
        size = torch.tensor([height, width], dtype=dtype, device=points.device)
        pixels = torch.round(torch.minimum(((points.to(dtype) + 1) * size / 2).clamp_min(0), size - 1))
    else:
        dtype = np.float64 if points.dtype == np.float64 else np.float32
        size = np.array([height, width], dtype=dtype)
        pixels = np.round(np.clip((points.astype(dtype) + 1) * size / 2, 0, size - 1))

    # 2. Integer displacement per step, clamped to the window.
    delta = pixels[..., 1:, :, :] - pixels[..., :-1, :, :]  # (b... t-1 n 2)
    if _is_tensor(delta):
        delta = delta.clamp(-radius, radius).to(_torch_module().int64)
    else:
        delta = np.clip(delta, -radius, radius).astype(np.int64)

    # 3. Row-major class index within the window.
    return (delta[..., 0] + radius) * window + (delta[..., 1] + radius)


def classes_to_displacement(
    classes: Any,  # (b... t-1 n) int, numpy or torch
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
    window: int = DEFAULT_WINDOW,
) -> Any:  # (b... t-1 n 2) float32 normalised (row, col) displacement, same kind as classes
    """Displacement classes -> per-step displacement in normalised units (``pixels * 2 / S``)."""
    _check_kind("classes", classes)
    window = _check_window(window)
    height, width = _check_image_size(image_size)
    if classes.ndim < 2:
        raise ValueError(f"classes must have shape (..., T-1, N), got {tuple(classes.shape)}")
    if not _is_integer_dtype(classes):
        raise ValueError(f"classes must be an integer array, got dtype {classes.dtype}")
    n_classes = window * window
    if classes.size if isinstance(classes, np.ndarray) else classes.numel():
        low, high = int(classes.min()), int(classes.max())
        if low < 0 or high >= n_classes:
            raise ValueError(
                f"classes of shape {tuple(classes.shape)} must lie in [0, {n_classes}) for window={window}, "
                f"got range [{low}, {high}]"
            )
    radius = window // 2

    if _is_tensor(classes):
        torch = _torch_module()
        classes = classes.to(torch.int64)
        delta = torch.stack([classes // window - radius, classes % window - radius], dim=-1)
        scale = torch.tensor([2 / height, 2 / width], dtype=torch.float32, device=classes.device)
        return delta.to(torch.float32) * scale
    classes = classes.astype(np.int64)
    delta = np.stack([classes // window - radius, classes % window - radius], axis=-1)
    scale = np.array([2 / height, 2 / width], dtype=np.float32)
    return delta.astype(np.float32) * scale


def classes_to_points(
    classes: Any,  # (b... t-1 n) int, numpy or torch
    start: Any,  # (b... n 2) normalised frame-0 (row, col), numpy or torch
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
    window: int = DEFAULT_WINDOW,
) -> Any:  # (b... t n 2) float32 normalised (row, col), same kind (and device) as classes
    """Decode tracks: ``points[..., 0, :, :] = start``, later frames add the cumulative displacements.

    Positions are not clamped to [-1, 1]: the classes say where a point went, even off-image.
    """
    displacement = classes_to_displacement(classes, image_size, window)  # (b... t-1 n 2)
    expected = tuple(classes.shape[:-2]) + tuple(classes.shape[-1:]) + (2,)
    _check_kind("start", start)
    if tuple(start.shape) != expected:
        raise ValueError(
            f"start must have shape (..., N, 2) = {expected} to match classes of shape "
            f"{tuple(classes.shape)}, got {tuple(start.shape)}"
        )

    if _is_tensor(classes):
        torch = _torch_module()
        start = torch.as_tensor(start, dtype=torch.float32, device=classes.device)
        offsets = torch.cumsum(displacement, dim=-3)
        return torch.cat([start[..., None, :, :], start[..., None, :, :] + offsets], dim=-3)
    if _is_tensor(start):
        start = start.detach().cpu().numpy()
    start = np.asarray(start, dtype=np.float32)
    offsets = np.cumsum(displacement, axis=-3)
    return np.concatenate([start[..., None, :, :], start[..., None, :, :] + offsets], axis=-3)


def logits_to_points(
    logits: Any,  # (b... t-1 n c) torch logits over the window's classes
    start: Any,  # (b... n 2) normalised frame-0 (row, col)
    image_size: tuple[int, int] = DEFAULT_IMAGE_SIZE,
    window: int = DEFAULT_WINDOW,
    decode: str = "argmax",
) -> Any:  # (b... t n 2) float32 normalised (row, col), on the logits' device
    """Decode tracks from displacement-class logits.

    - ``argmax``: the most likely class of every point-step (the paper's and the reference's). A
      point-step the decoder is unsure about takes one whole-pixel class; the same class step
      after step draws a straight line.
    - ``expected``: the expected displacement under the softmax, a sub-pixel step. Static points
      drift by the small mass off the centre class.
    - ``expected_moving``: the argmax decides whether a point-step moves; one whose argmax is the
      zero-motion class stays, a moving one takes the expected displacement.
    """
    if decode not in DECODINGS:
        raise ValueError(f"decode must be one of {DECODINGS}, got {decode!r}")
    torch = _torch_module()
    if torch is None or not isinstance(logits, torch.Tensor):
        raise ValueError(f"logits must be a torch tensor, got {type(logits).__name__}")
    window = _check_window(window)
    if logits.ndim < 3 or logits.shape[-1] != window * window:
        raise ValueError(
            f"logits must have shape (..., T-1, N, {window * window}) for window={window}, got {tuple(logits.shape)}"
        )
    argmax = logits.argmax(-1)
    points = classes_to_points(argmax, start, image_size, window)  # checks start; frame 0 is start
    if decode == "argmax":
        return points
    table = classes_to_displacement(torch.arange(window * window, device=logits.device)[None], image_size, window)[0]
    step = torch.softmax(logits.float(), dim=-1) @ table  # (b... t-1 n 2)
    if decode == "expected_moving":
        step = torch.where((argmax == window * window // 2)[..., None], 0.0, step)
    first = points[..., :1, :, :]
    return torch.cat([first, first + step.cumsum(dim=-3)], dim=-3)
