"""Batched ensemble layers: E independent MLPs evaluated as one tensor program.

The member dimension lives in the weights (``[E, in, out]``), so a forward pass over all
members is one ``torch.baddbmm`` per layer instead of a Python loop over members.
The dynamics ensemble and the batched critics are both built from these layers.
"""

import math

import torch as th
from torch import nn


class EnsembleLinear(nn.Module):
    """
    ``ensemble_size`` independent affine maps applied to a ``[E, batch, in_features]`` input.

    :param ensemble_size: Number of members E.
    :param in_features: Input width.
    :param out_features: Output width.
    """

    def __init__(self, ensemble_size: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.ensemble_size = ensemble_size
        self.in_features = in_features
        self.out_features = out_features
        self.weight = nn.Parameter(th.empty(ensemble_size, in_features, out_features))
        self.bias = nn.Parameter(th.empty(ensemble_size, 1, out_features))
        self.reset_parameters()

    def reset_parameters(self) -> None:
        # Same scheme as ``nn.Linear`` (Kaiming uniform), drawn independently per member.
        bound = 1.0 / math.sqrt(self.in_features)
        nn.init.uniform_(self.weight, -bound, bound)
        nn.init.uniform_(self.bias, -bound, bound)

    def forward(self, x: th.Tensor) -> th.Tensor:
        return th.baddbmm(self.bias, x, self.weight)

    def extra_repr(self) -> str:
        return f"ensemble_size={self.ensemble_size}, in_features={self.in_features}, out_features={self.out_features}"


class EnsembleMLP(nn.Module):
    """
    An ensemble of MLPs with identical architecture, evaluated in one batched pass.

    :param ensemble_size: Number of members E.
    :param in_features: Input width.
    :param out_features: Output width.
    :param hidden_sizes: Width of each hidden layer.
    :param activation_fn: Activation class applied after every hidden layer.
    """

    def __init__(
        self,
        ensemble_size: int,
        in_features: int,
        out_features: int,
        hidden_sizes: list[int],
        activation_fn: type[nn.Module] = nn.SiLU,
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        last = in_features
        for width in hidden_sizes:
            layers += [EnsembleLinear(ensemble_size, last, width), activation_fn()]
            last = width
        layers.append(EnsembleLinear(ensemble_size, last, out_features))
        self.net = nn.Sequential(*layers)
        self.ensemble_size = ensemble_size

    def forward(self, x: th.Tensor) -> th.Tensor:
        """
        :param x: ``[E, batch, in_features]``, or ``[batch, in_features]`` to feed every
            member the same input.
        :return: ``[E, batch, out_features]``
        """
        if x.dim() == 2:
            x = x.unsqueeze(0).expand(self.ensemble_size, -1, -1)
        return self.net(x)
