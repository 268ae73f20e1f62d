"""Stacks of independent MLPs evaluated in one batched matmul per layer.

The experts of a mixture are small networks of identical shape. Running them one after
another costs one Python round trip and one small GEMM per expert and layer; stacking
their weights as ``(num_experts, in, out)`` tensors runs all of them at once, which is
what makes 3000 full-batch epochs take seconds on a CPU.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import torch
from torch import nn

__all__ = ["BatchedLinear", "BatchedMLP", "ACTIVATIONS", "init_linear"]

# In-place forms: each acts on the fresh output of a matmul, which autograd does not
# need again, so no activation tensor is allocated (a measurable share of a CPU epoch).
ACTIVATIONS: dict[str, Callable[[torch.Tensor], torch.Tensor]] = {
    "relu": torch.relu_,
    "tanh": torch.tanh_,
    "elu": lambda x: nn.functional.elu(x, inplace=True),
}


def init_linear(weight: torch.Tensor, bias: torch.Tensor, fan_in: int, generator: torch.Generator | None) -> None:
    """torch's default ``nn.Linear`` initialisation, U(-1/sqrt(fan_in), 1/sqrt(fan_in)), seeded."""
    bound = 1.0 / math.sqrt(fan_in)
    with torch.no_grad():
        weight.uniform_(-bound, bound, generator=generator)
        bias.uniform_(-bound, bound, generator=generator)


class BatchedLinear(nn.Module):
    """``num_members`` independent linear layers.

    Shapes: input ``(batch, in)`` (shared by all members) or ``(members, batch, in)``;
    output ``(members, batch, out)``.
    """

    def __init__(self, num_members: int, in_features: int, out_features: int) -> None:
        super().__init__()
        self.in_features = in_features
        self.weight = nn.Parameter(torch.empty(num_members, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(num_members, 1, out_features))
        self.reset_parameters()

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        init_linear(self.weight, self.bias, self.in_features, generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.dim() == 2:
            # A broadcast view, not a copy; baddbmm fuses the bias into the GEMM.
            x = x.expand(self.weight.shape[0], *x.shape)
        return torch.baddbmm(self.bias, x, self.weight)


class BatchedMLP(nn.Module):
    """``num_members`` MLPs of widths ``sizes[0] -> ... -> sizes[-1]``.

    The activation follows every layer but the last (which stays linear: bottleneck
    codes and reconstructions are unbounded).
    """

    def __init__(self, num_members: int, sizes: Sequence[int], activation: str) -> None:
        super().__init__()
        self.layers = nn.ModuleList(
            BatchedLinear(num_members, n_in, n_out) for n_in, n_out in zip(sizes[:-1], sizes[1:])
        )
        self.activation = ACTIVATIONS[activation]

    def reset_parameters(self, generator: torch.Generator | None = None) -> None:
        for layer in self.layers:
            layer.reset_parameters(generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i < last:
                x = self.activation(x)
        return x
