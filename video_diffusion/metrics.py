"""Video metrics: PSNR, SSIM and LPIPS per clip (paper Table "Video Prediction").

Shape legend: b - clips, t - frames, c - channels (3), h w - frame size.

Inputs are float tensors (b t c h w) in [0, 1] holding the *generated* frames only (never the
given first frame, which would flatter every method alike). Each metric returns (b) values, one
per clip: the mean over its frames. Per frame they equal scikit-image's

- ``peak_signal_noise_ratio(target, pred, data_range=1)``   (inf for identical frames, as there)
- ``structural_similarity(target, pred, channel_axis=-1, data_range=1, gaussian_weights=True,
  sigma=1.5, use_sample_covariance=False)``: an 11 x 11 Gaussian window (sigma 1.5, truncated at
  3.5 sigma), population covariance, K1 0.01, K2 0.03, the mean over the pixels at least 5 from
  the border and over channels. The border cropping makes scikit-image's padding mode irrelevant,
  so a valid convolution computes exactly that.
- LPIPS (Zhang et al. 2018) of the ``lpips`` package with its AlexNet backbone, on [-1, 1]
  inputs. The backbone's ImageNet weights (torchvision's ``alexnet-owt-7be5be79.pth``) are read
  from the local torch hub cache only; without the file ``LPIPS`` raises ``WeightsUnavailable``
  naming where to put it, and evaluations report LPIPS as unavailable. Lower is better.
- sharpness: the generated frames' fine detail relative to the real frames', the energy of the
  3 x 3 Laplacian (scikit-image's ``filters.laplace``, on the pixels at least 1 from the border)
  summed over frames, channels and pixels, generated over real. 1 is as detailed as the real
  frames, below 1 blurrier. PSNR rewards a blurred mean over a sharp wrong guess, so a sampler or
  model that gains PSNR by blurring shows here. It counts grain (left-over sampling noise) as detail
  too, so a score near or above 1 is read beside the frames.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from einops import rearrange

from amplify_wm.models.encoders import WeightsUnavailable

ALEXNET_FILE = "alexnet-owt-7be5be79.pth"  # torchvision's ImageNet AlexNet (what lpips loads)
SSIM_SIGMA, SSIM_TRUNCATE, SSIM_K1, SSIM_K2 = 1.5, 3.5, 0.01, 0.03


def _check(pred: torch.Tensor, target: torch.Tensor) -> None:
    if pred.shape != target.shape or pred.ndim != 5 or pred.shape[2] != 3:
        raise ValueError(
            f"pred and target must be (b t 3 h w) of one shape, got {tuple(pred.shape)} and {tuple(target.shape)}"
        )
    if not (pred.is_floating_point() and target.is_floating_point()):
        raise ValueError(f"pred and target must be float in [0, 1], got {pred.dtype} and {target.dtype}")


def psnr(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(b t 3 h w) in [0, 1] -> (b) float64: per-frame PSNR (data range 1), averaged over frames."""
    _check(pred, target)
    mse = (pred.double() - target.double()).pow(2).mean(dim=(2, 3, 4))  # (b t)
    return (10 * torch.log10(1.0 / mse)).mean(dim=1)


LAPLACIAN = ((0.0, 1.0, 0.0), (1.0, -4.0, 1.0), (0.0, 1.0, 0.0))  # skimage.filters.laplace's, negated


def sharpness(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(b t 3 h w) in [0, 1] -> (b) float64: Laplacian energy of pred over that of target, per clip (nan if
    target is flat)."""
    _check(pred, target)
    kernel = torch.tensor(LAPLACIAN, dtype=torch.float64, device=pred.device).view(1, 1, 3, 3)

    def energy(z: torch.Tensor) -> torch.Tensor:  # (b) sum of the squared valid Laplacian
        lap = F.conv2d(rearrange(z.double(), "b t c h w -> (b t c) 1 h w"), kernel)
        return lap.pow(2).view(z.shape[0], -1).sum(dim=1)

    real = energy(target)
    return energy(pred) / torch.where(real > 0, real, torch.nan)


def _gaussian_window(device) -> torch.Tensor:
    radius = int(SSIM_TRUNCATE * SSIM_SIGMA + 0.5)  # as scipy.ndimage: 5 -> an 11-tap window
    x = torch.arange(-radius, radius + 1, dtype=torch.float64, device=device)
    w = torch.exp(-0.5 * (x / SSIM_SIGMA) ** 2)
    return w / w.sum()


def ssim(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(b t 3 h w) in [0, 1] -> (b) float64: per-frame SSIM as scikit-image computes it, averaged over frames."""
    _check(pred, target)
    b, t = pred.shape[:2]
    x = rearrange(pred.double(), "b t c h w -> (b t c) 1 h w")
    y = rearrange(target.double(), "b t c h w -> (b t c) 1 h w")
    w = _gaussian_window(x.device)
    if min(x.shape[-2:]) < len(w):
        raise ValueError(f"SSIM needs frames of at least {len(w)} x {len(w)} px, got {tuple(pred.shape[-2:])}")

    def blur(z: torch.Tensor) -> torch.Tensor:  # separable, valid: only the pixels skimage keeps
        z = F.conv2d(z, w.view(1, 1, -1, 1))
        return F.conv2d(z, w.view(1, 1, 1, -1))

    ux, uy = blur(x), blur(y)
    vx, vy, vxy = blur(x * x) - ux * ux, blur(y * y) - uy * uy, blur(x * y) - ux * uy
    c1, c2 = SSIM_K1**2, SSIM_K2**2  # data range 1
    s = ((2 * ux * uy + c1) * (2 * vxy + c2)) / ((ux * ux + uy * uy + c1) * (vx + vy + c2))
    per_channel = s.mean(dim=(1, 2, 3)).view(b, t, 3)
    return per_channel.mean(dim=2).mean(dim=1)


METRICS = ("psnr", "ssim", "sharpness", "lpips")  # every per-clip score an evaluation keeps


def clip_scores(pred: torch.Tensor, target: torch.Tensor, lpips_metric=None) -> dict[str, list[float]]:
    """(b t 3 h w) x2 in [0, 1] -> every metric of ``METRICS`` per clip (LPIPS only with a metric given)."""
    out = {
        "psnr": psnr(pred, target).tolist(),
        "ssim": ssim(pred, target).tolist(),
        "sharpness": sharpness(pred, target).tolist(),
    }
    if lpips_metric is not None:
        out["lpips"] = lpips_metric(pred, target).tolist()
    return out


def alexnet_weights_path() -> Path:
    """Where torchvision (and so lpips) looks for the AlexNet ImageNet weights."""
    return Path(torch.hub.get_dir()) / "checkpoints" / ALEXNET_FILE


class LPIPS(torch.nn.Module):
    """The ``lpips`` package's AlexNet LPIPS, with the backbone read from the local torch cache only.

    ``random_backbone=True`` keeps a randomly initialised AlexNet: for tests of the wiring only,
    never for a reported number.
    """

    def __init__(self, weights_path: str | Path | None = None, random_backbone: bool = False):
        super().__init__()
        try:
            import lpips
        except ImportError as err:
            raise WeightsUnavailable(
                "LPIPS needs the lpips package: pip install lpips (a dependency of amplify-wm: reinstall it)"
            ) from err
        path = Path(weights_path) if weights_path is not None else alexnet_weights_path()
        if not random_backbone and not path.is_file():
            raise WeightsUnavailable(
                f"LPIPS needs torchvision's ImageNet AlexNet weights: place {ALEXNET_FILE} at {path} (download "
                f"https://download.pytorch.org/models/{ALEXNET_FILE} on a machine with internet); nothing is downloaded"
            )
        # pnet_rand: lpips must not build torchvision's pretrained AlexNet itself (it would download it);
        # its linear layers (shipped inside the package) are loaded as usual.
        self.net = lpips.LPIPS(net="alex", pnet_rand=True, verbose=False).eval().requires_grad_(False)
        self.random_backbone = random_backbone
        if not random_backbone:
            self.load_backbone(torch.load(path, map_location="cpu", weights_only=True), str(path))

    def load_backbone(self, state: dict[str, torch.Tensor], where: str) -> None:
        """Copy torchvision AlexNet ``features.<i>.*`` weights into lpips' slices (strictly)."""
        targets = {}
        for slice_name in ("slice1", "slice2", "slice3", "slice4", "slice5"):
            for name, tensor in getattr(self.net.net, slice_name).state_dict().items():
                targets[f"features.{name}"] = (slice_name, name, tensor)
        missing = [k for k in targets if k not in state]
        if missing:
            raise WeightsUnavailable(f"{where} is not torchvision's AlexNet: it lacks {missing[:3]}")
        for key, (slice_name, name, tensor) in targets.items():
            if state[key].shape != tensor.shape:
                raise WeightsUnavailable(
                    f"{where}: {key} has shape {tuple(state[key].shape)}, expected {tuple(tensor.shape)}"
                )
            module = getattr(self.net.net, slice_name)
            module.state_dict()[name].copy_(state[key])

    @torch.no_grad()
    def forward(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """(b t 3 h w) in [0, 1] -> (b) float64: per-frame LPIPS averaged over frames."""
        _check(pred, target)
        b = pred.shape[0]
        dev = next(self.net.parameters()).device
        x = rearrange(pred.float(), "b t c h w -> (b t) c h w").to(dev) * 2 - 1
        y = rearrange(target.float(), "b t c h w -> (b t) c h w").to(dev) * 2 - 1
        d = self.net(x, y).flatten()  # (b t)
        return d.double().view(b, -1).mean(dim=1).cpu()


def lpips_or_reason(weights_path: str | Path | None = None) -> tuple[LPIPS | None, str | None]:
    """The LPIPS metric, or None and the reason it is unavailable (the file to place)."""
    try:
        return LPIPS(weights_path), None
    except WeightsUnavailable as err:
        return None, str(err)


def summary(values: dict[str, list[float]]) -> dict:
    """Per metric its mean and standard error of the mean (None where undefined), and the count ``n``."""
    out = {}
    for k, v in values.items():
        arr = np.asarray(v, dtype=np.float64)
        out[k] = float(arr.mean()) if len(arr) else None
        out[f"{k}_sem"] = float(arr.std(ddof=1) / np.sqrt(len(arr))) if len(arr) > 1 else None
    out["n"] = len(next(iter(values.values())))
    return out
