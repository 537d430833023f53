"""Registration: which parameters of a model get Kronecker factors and which get a free-parameter block."""

from __future__ import annotations

import warnings
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field

from torch import nn

from sb3_kfac.kfac.layers import (
    FreeParameterHelper,
    LayerHelper,
    ModuleHelper,
    layer_helper_type,
    module_helper,
    registered_layer_types,
)

# K-FAC as implemented here assumes every use of a weight sees independent inputs: recurrent cells reuse
# their weights across time steps, for which the factorization is not defined.
_RECURRENT = (nn.RNNBase, nn.RNNCellBase)


@dataclass
class Registration:
    """The model's parameters split into curvature blocks."""

    module_helpers: list[ModuleHelper] = field(default_factory=list)
    free_helpers: list[FreeParameterHelper] = field(default_factory=list)

    @property
    def helpers(self) -> list[LayerHelper]:
        return [*self.module_helpers, *self.free_helpers]


def register(model: nn.Module, max_dense_dim: int, params: Iterable[nn.Parameter] | None = None) -> Registration:
    """Split the trainable parameters of ``model`` (or those of them in ``params``) into K-FAC blocks.

    ``nn.Linear`` and ``nn.Conv2d`` (groups 1, zero padding) own their weight and bias as one Kronecker-
    factored block. Every other trainable parameter is a free parameter with its own exact Fisher block.
    Leaf modules of other types that own trainable parameters trigger one warning per type.

    :param model: the model whose modules are searched for layers
    :param max_dense_dim: free parameters with more elements get a diagonal block
    :param params: the parameters to register (default: every trainable one); a layer's weight and bias
        must be in it together or not at all, since they share one Kronecker-factored block
    """
    registration = Registration()
    claimed: set[int] = set()
    uses = Counter(id(p) for module in model.modules() for p in module.parameters(recurse=False))
    owned = None if params is None else {id(p) for p in params}
    unsupported: set[str] = set()
    for name, module in model.named_modules():
        own = [p for p in module.parameters(recurse=False) if p.requires_grad]
        if owned is not None:
            mine = [p for p in own if id(p) in owned]
            if mine and len(mine) < len(own) and layer_helper_type(module) is not None:
                raise ValueError(
                    f"KFACOptimizer: params holds part of {type(module).__name__} '{name}' (allowed: all of a layer's "
                    "trainable parameters or none, since weight and bias share one Kronecker-factored block)"
                )
            own = mine
        if not own:
            continue
        weight = getattr(module, "weight", None)
        bias = getattr(module, "bias", None)
        layer_params = [weight] + ([bias] if isinstance(bias, nn.Parameter) and bias.requires_grad else [])
        shared = any(uses[id(p)] > 1 for p in layer_params if p is not None)
        helper = None
        if isinstance(weight, nn.Parameter) and weight.requires_grad and not shared:
            helper = module_helper(name or type(module).__name__, module, layer_params)  # type: ignore[arg-type]
        if helper is not None:
            registration.module_helpers.append(helper)
            claimed.update(id(p) for p in layer_params)
        elif (helper_type := layer_helper_type(module)) is not None:
            reason = (
                "its weight is shared with another module"
                if shared
                else "its weight is frozen"
                if not (isinstance(weight, nn.Parameter) and weight.requires_grad)
                else helper_type.unsupported(module)
            )
            warnings.warn(
                f"KFACOptimizer: {type(module).__name__} '{name}' gets free-parameter Fisher blocks: {reason}.",
                stacklevel=3,
            )
        elif isinstance(module, _RECURRENT):  # its own warning: the reason differs from "type not supported"
            warnings.warn(
                f"KFACOptimizer: {type(module).__name__} '{name}' is recurrent; Kronecker factors are not defined "
                "for weights reused across time steps, so its parameters get free-parameter Fisher blocks.",
                stacklevel=3,
            )
        elif not list(module.children()):
            unsupported.add(type(module).__name__)
    for type_name in sorted(unsupported):
        warnings.warn(
            f"KFACOptimizer: module type {type_name} has no Kronecker factors (registered: {registered_layer_types()}; "
            "sb3_kfac.kfac.register_layer_helper adds one); its "
            f"parameters get free-parameter Fisher blocks (dense up to max_dense_dim={max_dense_dim} elements, "
            "diagonal beyond).",
            stacklevel=3,
        )
    for name, param in model.named_parameters():
        if param.requires_grad and id(param) not in claimed and (owned is None or id(param) in owned):
            registration.free_helpers.append(FreeParameterHelper(name, param, max_dense_dim))
            claimed.add(id(param))
    return registration
