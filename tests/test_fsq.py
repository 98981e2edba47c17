"""Finite Scalar Quantization: bijective implicit codebook, the paper's formula, straight-through gradient.

Shape legend: b - batch, d - FSQ dimensions, k - codebook size.
"""

from __future__ import annotations

import math

import pytest
import torch

from amplify_wm.models.fsq import FSQ

LEVELS = [8, 8, 6, 5]  # AMPLIFY default -> 1920 codes


def _expected_code(x: float, level: int, eps: float = 1e-3) -> float:
    """The FSQ formula for one scalar, written with math only."""
    half_l = (level - 1) * (1 + eps) / 2
    offset = 0.5 if level % 2 == 0 else 0.0
    shift = math.atanh(offset / half_l)
    bounded = math.tanh(x + shift) * half_l - offset
    return round(bounded) / (level // 2)  # Python round is half-to-even, like torch.round


def test_sizes_and_buffers():
    fsq = FSQ(LEVELS)
    assert fsq.dim == 4
    assert fsq.codebook_size == 1920
    assert fsq._basis.tolist() == [1, 8, 64, 384]
    assert fsq._levels.dtype == fsq._basis.dtype == torch.int64
    assert fsq.state_dict() == {}  # buffers are derived from the config, not saved


def test_implicit_codebook_is_a_bijection():
    fsq = FSQ(LEVELS)
    codebook = fsq.implicit_codebook()  # (k d)
    assert codebook.shape == (1920, 4) and codebook.dtype == torch.float32
    indices = fsq.codes_to_indices(codebook)
    assert indices.dtype == torch.int64
    assert torch.equal(indices, torch.arange(1920))
    assert torch.unique(codebook, dim=0).shape[0] == 1920
    assert torch.equal(fsq.indices_to_codes(indices), codebook)
    # Every code is reachable: invert bound() at each grid point and quantise.
    levels = torch.tensor(LEVELS, dtype=torch.float64)
    half_l = (levels - 1) * 1.001 / 2
    offset = (levels % 2 == 0).double() * 0.5
    z = torch.atanh((codebook.double() * (levels // 2) + offset) / half_l) - torch.atanh(offset / half_l)
    codes, reached = fsq(z)
    assert torch.equal(codes, codebook)
    assert torch.equal(reached, torch.arange(1920))


def test_codebook_values_per_level():
    fsq = FSQ([8, 5])
    codebook = fsq.implicit_codebook()
    assert sorted(set(codebook[:, 0].tolist())) == [i / 4 for i in range(-4, 4)]  # even: -1 … 3/4
    assert sorted(set(codebook[:, 1].tolist())) == [i / 2 for i in range(-2, 3)]  # odd: -1 … 1


def test_quantize_matches_formula_by_hand():
    fsq = FSQ([8, 5])
    values = [-50.0, -1.3, -0.4, 0.0, 0.2, 0.7, 1.9, 50.0]
    z = torch.tensor([[v, v] for v in values])  # (b d)
    codes, indices = fsq(z)
    expected = torch.tensor([[_expected_code(v, 8), _expected_code(v, 5)] for v in values])
    assert torch.allclose(codes, expected, atol=1e-6)
    # Saturation: the top of each grid.
    assert codes[-1].tolist() == [0.75, 1.0]
    assert codes[0].tolist() == [-1.0, -1.0]
    # Zero: the centre for the odd level; the even level gives what the formula gives.
    assert codes[3, 1].item() == 0.0
    assert codes[3, 0].item() == _expected_code(0.0, 8)
    assert torch.equal(indices, fsq.codes_to_indices(codes))


def test_quantize_outputs_lie_on_the_grid():
    fsq = FSQ(LEVELS)
    z = torch.randn(64, 4, generator=torch.Generator().manual_seed(0)) * 3
    codes, indices = fsq(z)
    assert codes.dtype == torch.float32 and indices.shape == (64,)
    assert codes.min() >= -1 and codes.max() <= 1
    half_width = torch.tensor(LEVELS) // 2
    scaled = codes * half_width
    assert torch.equal(scaled, scaled.round())
    assert torch.equal(fsq.indices_to_codes(indices), codes)
    assert indices.min() >= 0 and indices.max() < 1920


def test_straight_through_gradient():
    fsq = FSQ([8, 5])
    z = torch.tensor([[0.3, -0.8], [1.2, 0.05]], requires_grad=True)
    fsq.quantize(z).sum().backward()
    assert (z.grad != 0).all()
    # Expected: d/dz bound(z) / half_width = (1 - tanh²(z + shift)) * half_l / half_width.
    expected = []
    for row in z.detach().tolist():
        grads = []
        for x, level in zip(row, [8, 5]):
            half_l = (level - 1) * 1.001 / 2
            shift = math.atanh((0.5 if level % 2 == 0 else 0.0) / half_l)
            grads.append((1 - math.tanh(x + shift) ** 2) * half_l / (level // 2))
        expected.append(grads)
    assert torch.allclose(z.grad, torch.tensor(expected), atol=1e-5)


def test_forward_computes_in_float32():
    fsq = FSQ(LEVELS)
    z = torch.randn(2, 3, 4, generator=torch.Generator().manual_seed(1))
    codes, indices = fsq(z.to(torch.bfloat16))
    assert codes.dtype == torch.float32 and indices.shape == (2, 3)
    assert torch.equal(codes, fsq(z.to(torch.bfloat16).float())[0])
    with torch.autocast(device_type="cpu", dtype=torch.bfloat16):
        codes_autocast, _ = fsq(z)
    assert codes_autocast.dtype == torch.float32
    assert torch.equal(codes_autocast, fsq(z)[0])


def test_wrong_last_dim_raises():
    fsq = FSQ(LEVELS)
    with pytest.raises(ValueError, match=r"\(2, 3\)"):
        fsq(torch.zeros(2, 3))
    with pytest.raises(ValueError, match="codes"):
        fsq.codes_to_indices(torch.zeros(5))


@pytest.mark.parametrize("levels", [[1], [8, 1], [2.5], []])
def test_bad_levels_raise(levels):
    with pytest.raises(ValueError):
        FSQ(levels)


def test_out_of_range_indices_raise():
    fsq = FSQ([8, 5])
    with pytest.raises(ValueError, match="40"):
        fsq.indices_to_codes(torch.tensor([0, 40]))
    with pytest.raises(ValueError, match="integer"):
        fsq.indices_to_codes(torch.tensor([0.0]))
