"""Independent reference computations for the K-FAC tests.

Nothing here uses sb3_kfac: activations come from explicit functional forward passes, convolution patches
from explicit loops over output positions, per-sample output gradients from autograd on the sum of
per-sample losses, and the damped natural gradient from a dense solve with an explicit Kronecker product.
"""

from __future__ import annotations

import torch
from torch import Tensor


def homogeneous(rows: Tensor) -> Tensor:
    return torch.cat([rows, torch.ones(rows.shape[0], 1, dtype=rows.dtype)], dim=1)


def conv_patches(x: Tensor, kernel: int, stride: int, padding: int) -> Tensor:
    """Patches by explicit loops: shape (B, L, C·k·k), channel-major inside a patch, row-major positions."""
    batch, channels, height, width = x.shape
    padded = torch.zeros(batch, channels, height + 2 * padding, width + 2 * padding, dtype=x.dtype)
    padded[:, :, padding : padding + height, padding : padding + width] = x
    out_h = (height + 2 * padding - kernel) // stride + 1
    out_w = (width + 2 * padding - kernel) // stride + 1
    patches = []
    for i in range(out_h):
        for j in range(out_w):
            window = padded[:, :, i * stride : i * stride + kernel, j * stride : j * stride + kernel]
            patches.append(window.reshape(batch, -1))
    return torch.stack(patches, dim=1)


def kfac_factors(inputs: Tensor, output_grads: Tensor) -> tuple[Tensor, Tensor]:
    """A and G from per-(sample, position) rows.

    :param inputs: homogeneous inputs ā, shape (B, L, dim A)
    :param output_grads: per-sample output gradients ∂ℓᵢ/∂s_{i,t}, shape (B, L, dim G)
    """
    batch, positions, _ = inputs.shape
    a = torch.einsum("bli,blj->ij", inputs, inputs) / (batch * positions)
    g = torch.einsum("bli,blj->ij", output_grads, output_grads) / batch
    return a, g


def vec(matrix: Tensor) -> Tensor:
    """Column-stacking vec, the convention under which vec(G X A) = (A ⊗ G) vec(X)."""
    return matrix.T.reshape(-1)


def unvec(vector: Tensor, rows: int, cols: int) -> Tensor:
    return vector.reshape(cols, rows).T


def damped_kron_solve(a: Tensor, g: Tensor, grad: Tensor, damping: float) -> Tensor:
    """(A ⊗ G + λI)⁻¹ vec(grad) by a dense solve, returned as a matrix shaped like grad."""
    dense = torch.kron(a, g) + damping * torch.eye(a.shape[0] * g.shape[0], dtype=a.dtype)
    return unvec(torch.linalg.solve(dense, vec(grad)), *grad.shape)


def trust_scale(directions: list[Tensor], grads: list[Tensor], lr: float, kl_clip: float | None) -> float:
    if kl_clip is None:
        return 1.0
    vg = sum(float((v * g).sum()) for v, g in zip(directions, grads))
    return min(1.0, (kl_clip / (lr**2 * vg)) ** 0.5)
