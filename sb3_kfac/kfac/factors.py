"""The factor math: running averages of Kronecker factors, their eigendecompositions, and the damped solve.

Everything here is plain torch and knows nothing about layers: a :class:`Factor` is a symmetric positive
semi-definite matrix (or, for large free parameters, its diagonal) that is averaged over time and
decomposed from time to time; :func:`precondition` applies ``(A ⊗ G + λI)⁻¹`` to a gradient matrix.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor


class Factor:
    """One Kronecker factor: a running average and the eigendecomposition last computed from it.

    :param dim: side length of the (square) factor
    :param diagonal: keep only the diagonal (for free parameters too large for a dense block); the
        eigenbasis is then the identity and the eigenvalues are the diagonal itself
    :param eigh_dtype: the precision of the eigendecomposition (float64, or float32: about half the time on
        large factors); a factor kept in float64 is decomposed in float64 either way
    """

    def __init__(self, dim: int, diagonal: bool = False, eigh_dtype: torch.dtype = torch.float64) -> None:
        self.dim = dim
        self.diagonal = diagonal
        self.eigh_dtype = eigh_dtype
        self.value: Tensor | None = None
        self.eigvecs: Tensor | None = None
        self.eigvals: Tensor | None = None
        self.fixed = False  # never recorded: a free parameter's A side (identity)

    @classmethod
    def identity(cls, device: torch.device | None = None, dtype: torch.dtype | None = None) -> Factor:
        """The 1×1 factor [1]: the A side of a free parameter, which has no input activations.

        Stored as a diagonal factor, so that preconditioning skips its (trivial) rotations.
        """
        factor = cls(1, diagonal=True)
        factor.fixed = True
        factor.value = torch.ones(1, device=device, dtype=dtype)
        factor.eigvals = torch.ones(1, device=device, dtype=dtype)
        return factor

    @property
    def decomposed(self) -> bool:
        return self.eigvals is not None

    def update(self, new: Tensor, decay: float) -> None:
        """S ← d·S + (1−d)·S_new; the first update sets S = S_new."""
        if self.value is None:
            self.value = new.clone()
        else:
            self.value.mul_(decay).add_(new.to(self.value.device), alpha=1.0 - decay)

    def decompose(self) -> bool:
        """Refresh the eigendecomposition from the current running average (:meth:`decomposition_of` it).

        Returns False, keeping the last good decomposition, when the factor is not finite or the eigensolver fails.
        """
        if self.value is None:
            return False
        result = self.decomposition_of(self.value)
        if result is None:
            return False
        self.set_decomposition(*result)
        return True

    def decomposition_of(self, value: Tensor, eigh_dtype: torch.dtype | None = None) -> tuple[Tensor, Tensor | None] | None:
        """The eigenvalues and eigenvectors (None for a diagonal factor) of ``value``, a value of this factor.

        Done in ``eigh_dtype`` (default: the factor's own) or the value's precision, if higher, on the symmetrized
        matrix, eigenvalues clamped at zero (the factor is PSD; negative values are round-off), returned in the
        value's dtype. None when the value is not finite or ``torch.linalg.eigh`` fails. Reads nothing of the
        factor but whether it is diagonal (and, without ``eigh_dtype``, its precision), so that it can run on a
        snapshot in another thread.
        """
        if not bool(torch.isfinite(value).all()):
            return None
        if self.diagonal:
            return value.clamp(min=0.0), None
        matrix = value.to(torch.promote_types(self.eigh_dtype if eigh_dtype is None else eigh_dtype, value.dtype))
        matrix = 0.5 * (matrix + matrix.T)
        try:
            eigvals, eigvecs = torch.linalg.eigh(matrix)
        except RuntimeError:  # torch raises torch.linalg.LinAlgError, a RuntimeError, on non-convergence
            return None
        if not (bool(torch.isfinite(eigvals).all()) and bool(torch.isfinite(eigvecs).all())):
            return None
        # row-major, as a decomposition received from another process is: a product's rounding depends on the layout
        return eigvals.clamp(min=0.0).to(value.dtype), eigvecs.to(value.dtype).contiguous()

    def set_decomposition(self, eigvals: Tensor, eigvecs: Tensor | None) -> None:
        """Take an eigendecomposition computed elsewhere (by another process of a data-parallel optimizer)."""
        self.eigvals = eigvals
        self.eigvecs = None if self.diagonal else eigvecs

    def to_(self, device: torch.device) -> None:
        """Move every tensor to ``device`` in place (the model moved)."""
        for name in ("value", "eigvecs", "eigvals"):
            tensor = getattr(self, name)
            if tensor is not None and tensor.device != device:
                setattr(self, name, tensor.to(device))

    def state_dict(self) -> dict[str, Any]:
        return {"value": self.value, "eigvecs": self.eigvecs, "eigvals": self.eigvals}

    def load_state_dict(self, state: dict[str, Any], device: torch.device, dtype: torch.dtype) -> None:
        for name in ("value", "eigvecs", "eigvals"):
            tensor = state.get(name)
            setattr(self, name, None if tensor is None else tensor.to(device=device, dtype=dtype).clone())


def precondition(grad: Tensor, a: Factor, g: Factor, damping: float) -> Tensor:
    """Return V with vec(V) = (A ⊗ G + λI)⁻¹ vec(grad), using the stored eigendecompositions.

    ``grad`` is the layer's gradient as a matrix of shape (dim G, dim A). With A = Q_A diag(e_A) Q_Aᵀ and
    G = Q_G diag(e_G) Q_Gᵀ, A ⊗ G + λI = (Q_A ⊗ Q_G) diag(e_A ⊗ e_G + λ) (Q_A ⊗ Q_G)ᵀ, hence
    V = Q_G [(Q_Gᵀ grad Q_A) ⊘ (e_G e_Aᵀ + λ)] Q_Aᵀ: the damping is exact, not split between the factors.
    """
    if a.eigvals is None or g.eigvals is None:
        raise RuntimeError("precondition: both factors must be decomposed first")
    q_a = None if a.diagonal else a.eigvecs
    q_g = None if g.diagonal else g.eigvecs
    rotated = grad if q_g is None else q_g.T @ grad
    rotated = rotated if q_a is None else rotated @ q_a
    rotated = rotated / (g.eigvals[:, None] * a.eigvals[None, :] + damping)
    rotated = rotated if q_g is None else q_g @ rotated
    return rotated if q_a is None else rotated @ q_a.T
