"""What each kind of layer contributes to K-FAC: its Kronecker factors and its gradient as a matrix.

A layer helper knows three things about one block of parameters:

* how a batch of inputs gives the A statistic (sum of ā āᵀ over rows, and the number of rows),
* how a batch of output gradients (or, for a free parameter, of per-sample gradients) gives the G
  statistic (sum of outer products of per-sample gradients, and the number of samples),
* how the block's tensors map to the matrix W̄ of shape (dim G, dim A) that the preconditioner acts on.

The bias is a homogeneous coordinate: W̄ = [W b] and ā = [a; 1].

Which helper a module gets is an open registry, as in kfac-pytorch: :func:`register_layer_helper` maps a module
type (and its subclasses) to a :class:`ModuleHelper` subclass, so that a new kind of layer is one new helper and
one registration. ``nn.Linear`` and ``nn.Conv2d`` are registered here; a module of no registered type gets
free-parameter Fisher blocks.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

# Unfolded convolution patches are processed in chunks of at most this many elements, so that the A
# statistic of a large image batch does not need the whole unfolded tensor in memory at once.
_UNFOLD_CHUNK_ELEMENTS = 2**24


class LayerHelper(ABC):
    """One block of the block-diagonal curvature.

    :param name: qualified name of the module (or parameter) in the model, used in messages and state dicts
    :param params: the block's parameters, in the order of :meth:`to_matrix`
    """

    a_dim: int
    g_dim: int

    def __init__(self, name: str, params: Sequence[nn.Parameter]) -> None:
        self.name = name
        self.params = list(params)

    def to_matrix(self, tensors: Sequence[Tensor]) -> Tensor:
        """Stack tensors shaped like :attr:`params` (gradients, values) into a (dim G, dim A) matrix."""
        weight = tensors[0].reshape(self.g_dim, -1)
        if len(tensors) == 1:
            return weight
        return torch.cat([weight, tensors[1].reshape(self.g_dim, 1)], dim=1)

    def from_matrix(self, matrix: Tensor) -> list[Tensor]:
        """The inverse of :meth:`to_matrix`: views shaped like :attr:`params`."""
        if len(self.params) == 1:
            return [matrix.reshape(self.params[0].shape)]
        weight, bias = self.params
        return [matrix[:, :-1].reshape(weight.shape), matrix[:, -1].reshape(bias.shape)]

    @abstractmethod
    def g_statistic(self, grads: Tensor) -> tuple[Tensor, int]:
        """Sum of per-sample gradient outer products and the number of samples they came from."""


class ModuleHelper(LayerHelper):
    """A layer with input activations: both factors are recorded by hooks on its module."""

    def __init__(self, name: str, module: nn.Module, params: Sequence[nn.Parameter]) -> None:
        super().__init__(name, params)
        self.module = module
        self.has_bias = len(self.params) == 2

    def _gram(self, rows: Tensor) -> Tensor:
        """Σ ā āᵀ over rows with ā = [a; 1], assembled in blocks rather than by appending a column of ones."""
        gram = rows.T @ rows
        if not self.has_bias:
            return gram
        dim = rows.shape[1]
        total = rows.sum(dim=0)
        out = rows.new_empty(dim + 1, dim + 1)
        out[:dim, :dim] = gram
        out[:dim, dim] = total
        out[dim, :dim] = total
        out[dim, dim] = rows.shape[0]
        return out

    @classmethod
    def unsupported(cls, module: nn.Module) -> str | None:
        """Why this helper cannot factor ``module`` (it then gets free-parameter blocks), or None if it can."""
        return None

    @abstractmethod
    def a_statistic(self, inputs: Tensor) -> tuple[Tensor, int]:
        """Sum of ā āᵀ over all rows (samples, and positions for weight sharing) and the number of rows."""

    def g_statistic(self, grad_output: Tensor) -> tuple[Tensor, int]:
        # The gradient reaching the output is (1/B)·∂ℓᵢ/∂sᵢ for a batch-mean loss: scaling by B recovers the
        # per-sample gradient. Positions that share the weight (conv pixels, sequence steps) are summed per
        # sample, so G is the mean over samples of Σ_t g_t g_tᵀ (the KFC convention).
        grad_output = self._batched(grad_output)
        batch = grad_output.shape[0]
        rows = self._output_rows(grad_output)
        return (rows.T @ rows).mul_(batch * batch), batch

    @abstractmethod
    def _batched(self, tensor: Tensor) -> Tensor:
        """An unbatched input or output (a single sample) as a batch of one."""

    @abstractmethod
    def _output_rows(self, grad_output: Tensor) -> Tensor:
        """Output gradients as a matrix with one row per (sample, position) and one column per output unit."""


class LinearHelper(ModuleHelper):
    """``nn.Linear``: A from the inputs, G from the output gradients. Extra leading dims count as positions."""

    def __init__(self, name: str, module: nn.Linear, params: Sequence[nn.Parameter]) -> None:
        super().__init__(name, module, params)
        self.g_dim = module.out_features
        self.a_dim = module.in_features + int(self.has_bias)

    def _batched(self, tensor: Tensor) -> Tensor:
        return tensor.unsqueeze(0) if tensor.dim() == 1 else tensor

    def a_statistic(self, inputs: Tensor) -> tuple[Tensor, int]:
        rows = inputs.reshape(-1, inputs.shape[-1])
        return self._gram(rows), rows.shape[0]

    def _output_rows(self, grad_output: Tensor) -> Tensor:
        return grad_output.reshape(-1, self.g_dim)


class Conv2dHelper(ModuleHelper):
    """``nn.Conv2d`` (KFC): A from unfolded input patches, G from output gradients at every position."""

    def __init__(self, name: str, module: nn.Conv2d, params: Sequence[nn.Parameter]) -> None:
        super().__init__(name, module, params)
        self.conv = module
        # 'valid' is the only string padding accepted by module_helper; it means no padding
        self.padding = (0, 0) if module.padding == "valid" else module.padding
        kernel_h, kernel_w = module.kernel_size
        self.g_dim = module.out_channels
        self.a_dim = module.in_channels * kernel_h * kernel_w + int(self.has_bias)

    @classmethod
    def unsupported(cls, module: nn.Module) -> str | None:
        assert isinstance(module, nn.Conv2d)
        # unfold cannot pad asymmetrically, as 'same' may
        if module.groups == 1 and module.padding_mode == "zeros" and module.padding != "same":
            return None
        return "groups > 1, a non-zero padding mode and padding='same' have no Kronecker factors here"

    def _batched(self, tensor: Tensor) -> Tensor:
        return tensor.unsqueeze(0) if tensor.dim() == 3 else tensor  # (C, H, W): one sample

    def a_statistic(self, inputs: Tensor) -> tuple[Tensor, int]:
        conv = self.conv
        inputs = self._batched(inputs)
        total = inputs.new_zeros(self.a_dim, self.a_dim)
        n_rows = 0
        per_sample = max(1, inputs[:1].numel() * conv.kernel_size[0] * conv.kernel_size[1])
        chunk = max(1, _UNFOLD_CHUNK_ELEMENTS // per_sample)
        for start in range(0, inputs.shape[0], chunk):
            # (b, C·kh·kw, L): channel-major, the same order as weight.reshape(out, -1)
            patches = F.unfold(
                inputs[start : start + chunk],
                kernel_size=conv.kernel_size,
                dilation=conv.dilation,
                padding=self.padding,  # type: ignore[arg-type]
                stride=conv.stride,
            )
            rows = patches.transpose(1, 2).reshape(-1, patches.shape[1])
            total += self._gram(rows)
            n_rows += rows.shape[0]
        return total, n_rows

    def _output_rows(self, grad_output: Tensor) -> Tensor:
        return grad_output.transpose(1, -1).reshape(-1, self.g_dim)


class FreeParameterHelper(LayerHelper):
    """A parameter of no supported layer (``log_std``, a norm's scale, ...): its exact Fisher block.

    It is a layer whose A factor is the 1×1 matrix [1]: G is the mean over samples of the outer product of
    the per-sample gradients of the flattened parameter, so the step is exactly (F + λI)⁻¹ ∇. Blocks larger
    than ``max_dense_dim`` keep only the diagonal of F.
    """

    a_dim = 1

    def __init__(self, name: str, param: nn.Parameter, max_dense_dim: int) -> None:
        super().__init__(name, [param])
        self.g_dim = param.numel()
        self.diagonal = self.g_dim > max_dense_dim

    def to_matrix(self, tensors: Sequence[Tensor]) -> Tensor:
        return tensors[0].reshape(self.g_dim, 1)

    def g_statistic(self, grads: Tensor) -> tuple[Tensor, int]:
        """``grads`` holds one per-sample gradient per row: shape ``(B, *param.shape)``."""
        rows = grads.reshape(grads.shape[0], self.g_dim)
        if self.diagonal:
            return (rows * rows).sum(dim=0), rows.shape[0]
        return rows.T @ rows, rows.shape[0]


_LAYER_HELPERS: dict[type[nn.Module], type[ModuleHelper]] = {}


def register_layer_helper(module_type: type[nn.Module], helper_type: type[ModuleHelper]) -> None:
    """Give modules of ``module_type``, and of its subclasses, Kronecker factors computed by ``helper_type``.

    The registration of the most derived type wins (a subclass may have a helper of its own); registering a
    type again replaces its helper. It applies to optimizers built afterwards.

    :param module_type: a subclass of ``nn.Module`` with a ``weight`` (and optionally a ``bias``) parameter
    :param helper_type: a subclass of :class:`ModuleHelper`, constructed as ``helper_type(name, module, params)``
    """
    if not (isinstance(module_type, type) and issubclass(module_type, nn.Module)):
        raise TypeError(f"register_layer_helper: invalid module_type={module_type!r}; allowed: a subclass of nn.Module")
    if not (isinstance(helper_type, type) and issubclass(helper_type, ModuleHelper)):
        raise TypeError(f"register_layer_helper: invalid helper_type={helper_type!r}; allowed: a subclass of ModuleHelper")
    _LAYER_HELPERS[module_type] = helper_type


def layer_helper_type(module: nn.Module) -> type[ModuleHelper] | None:
    """The helper registered for ``module``'s type or its nearest registered base class, or None."""
    for cls in type(module).__mro__:
        if cls in _LAYER_HELPERS:
            return _LAYER_HELPERS[cls]
    return None


def registered_layer_types() -> str:
    """The module types with a helper, by name, for messages."""
    return ", ".join(sorted(t.__name__ for t in _LAYER_HELPERS))


def module_helper(name: str, module: nn.Module, params: Sequence[nn.Parameter]) -> ModuleHelper | None:
    """The helper for a layer of a registered type that it supports, or None (free-parameter blocks then)."""
    helper_type = layer_helper_type(module)
    if helper_type is None or helper_type.unsupported(module) is not None:
        return None
    return helper_type(name, module, params)


register_layer_helper(nn.Linear, LinearHelper)
register_layer_helper(nn.Conv2d, Conv2dHelper)
