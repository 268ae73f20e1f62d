"""Which library multiplies the fast learner's matrices: torch's BLAS (MKL) or oneDNN.

torch's CPU wheels do ``nn.Linear``'s GEMMs with Intel's MKL. MKL picks its kernels by CPU *vendor*: on an AMD EPYC
with AVX-512 it runs its generic "Intel(R) Architecture processors" path (``MKL_VERBOSE=1`` says so), AVX2-wide.
oneDNN, which the same wheel carries (``torch.ops.mkldnn``), picks by the CPU's *features* and runs AVX-512 there:
a 256 x 256 x 256 float32 GEMM ran at 238 GFLOP/s with oneDNN against MKL's 117 on one thread of an idle Zen 5 EPYC
(390 against 221 on two; ``bench/update_step.py --part gemm``, bench/gemm). The maths is the same -- float32 GEMMs,
the same operands, another summation order: equal up to rounding.

:class:`OneDNNLinear` is ``nn.Linear`` (same parameters, same ``state_dict``, ``isinstance`` holds) whose forward
pass and both backward GEMMs are oneDNN matmuls (``torch.ops.mkldnn._linear_pointwise``, the kernel inductor uses
for CPU linears); :func:`use_onednn` turns a module's large enough ``nn.Linear`` layers into it, in place.
``fast_path(gemm=...)`` chooses: ``"auto"`` (default) is :func:`auto_gemm`'s answer for this CPU.

**Under ``torch.compile``** (``fast_path(compile=True)``) the same products are ``torch.library`` custom ops
(``torch.ops.rllib_moeguide.onednn_linear``, ``...onednn_mm_t``) with their backward registered: inductor keeps
them as opaque oneDNN calls and fuses the elementwise work around them, where it would otherwise lower every
``F.linear`` to torch's BLAS. Eagerly, the ``torch.autograd.Function`` form runs (a custom op costs more to dispatch
than it saves outside a compiled graph). :func:`onednn_linear` and :func:`onednn_linear_relu` pick the form.
"""

from __future__ import annotations

import os
from functools import lru_cache

import torch
import torch.nn.functional as F
from torch import nn

__all__ = [
    "GEMMS",
    "OneDNNLinear",
    "auto_gemm",
    "onednn_available",
    "onednn_linear",
    "onednn_linear_relu",
    "resolve_gemm",
    "use_onednn",
]

#: ``fast_path(gemm=...)``'s values.
GEMMS = ("auto", "onednn", "blas")

#: Layers with fewer input or output features keep torch's own kernel: oneDNN's fixed cost per call exceeds the work of
#: a thin product (forward + backward at batch 256 on a Zen 5 EPYC: 256 -> 1 0.09 ms against MKL's 0.04, 256 -> 6
#: 0.10 against 0.08; 14 -> 256 is 1.30x faster on one thread, level (0.97x) on two; bench/gemm).
MIN_FEATURES = 8


def onednn_available() -> bool:
    """True when this torch build carries oneDNN's linear kernel (``torch.ops.mkldnn._linear_pointwise``)."""
    try:
        return bool(torch.backends.mkldnn.is_available()) and hasattr(torch.ops.mkldnn, "_linear_pointwise")
    except (AttributeError, RuntimeError):
        return False


def _cpu_flags() -> tuple[str, set[str]]:
    """This CPU's vendor id and feature flags from /proc/cpuinfo (empty where there is none)."""
    vendor, flags = "", set()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "vendor_id" and not vendor:
                    vendor = value.strip()
                elif key == "flags" and not flags:
                    flags = set(value.split())
                if vendor and flags:
                    break
    except OSError:
        pass
    return vendor, flags


@lru_cache(maxsize=1)
def auto_gemm() -> str:
    """``"onednn"`` where MKL runs its vendor-generic path although the CPU has AVX-512 (a non-Intel CPU with
    ``avx512f``: measured 1.8-2.0x faster 256^3 GEMMs there) and oneDNN is available; ``"blas"`` (torch's own)
    otherwise: Intel CPUs (MKL's AVX-512 kernels), AVX2-only AMD CPUs (measured on a Zen 3 EPYC: oneDNN 0.46-0.93x per
    product, 0.79x per update; bench/gemm) and CPUs where it was not measured."""
    vendor, flags = _cpu_flags()
    if vendor and vendor != "GenuineIntel" and "avx512f" in flags and torch.backends.mkl.is_available():
        return "onednn" if onednn_available() else "blas"
    return "blas"


def resolve_gemm(gemm: str) -> str:
    """``"onednn"`` or ``"blas"`` for a ``fast_path(gemm=...)`` value (``"auto"``: :func:`auto_gemm`; the environment
    variable ``RLLIB_MOEGUIDE_GEMM`` = ``onednn``/``blas`` overrides ``auto``)."""
    if gemm not in GEMMS:
        raise ValueError(f"MoEGuideConfig.fast_path(gemm={gemm!r}): must be one of {', '.join(map(repr, GEMMS))}")
    if gemm == "auto":
        forced = os.environ.get("RLLIB_MOEGUIDE_GEMM", "").strip().lower()
        if forced in ("onednn", "blas"):
            return forced if forced == "blas" or onednn_available() else "blas"
        return auto_gemm()
    if gemm == "onednn" and not onednn_available():
        raise ValueError(
            "MoEGuideConfig.fast_path(gemm='onednn'): this torch build has no oneDNN linear kernel "
            "(torch.ops.mkldnn._linear_pointwise); use 'blas' or 'auto'"
        )
    return gemm


def _matmul(a: torch.Tensor, b_t: torch.Tensor) -> torch.Tensor:
    """``a @ b_t.T`` by oneDNN (strided views are fine: no copy)."""
    return torch.ops.mkldnn._linear_pointwise(a, b_t, None, "none", [], "")


def _linear_backward(ctx, grad_out: torch.Tensor, x: torch.Tensor, weight: torch.Tensor, matmul=None) -> tuple:
    """The gradients of y = x W^T + b at dy = ``grad_out``: dx = dy W, dW = dy^T x (oneDNN: :func:`_matmul`, or the
    custom op ``matmul`` in a compiled graph), db = sum over the batch; None for what needs none."""
    matmul = matmul or _matmul
    grad_x = matmul(grad_out, weight.t()) if ctx.needs_input_grad[0] else None
    grad_weight = matmul(grad_out.t(), x.t()) if ctx.needs_input_grad[1] else None
    grad_bias = grad_out.sum(0) if ctx.has_bias and ctx.needs_input_grad[2] else None
    return grad_x, grad_weight, grad_bias


def _takes(x: torch.Tensor, weight: torch.Tensor) -> bool:
    """Whether oneDNN's path takes these operands: float32 2-D inputs and weights on the CPU."""
    return x.dim() == 2 and x.dtype == torch.float32 and x.device.type == "cpu" and weight.dtype == torch.float32


class _OneDNNLinearFunction(torch.autograd.Function):
    """y = x W^T + b with the forward GEMM and both backward GEMMs (dx = dy W, dW = dy^T x) by oneDNN."""

    @staticmethod
    def forward(ctx, x, weight, bias):
        ctx.save_for_backward(x, weight)
        ctx.has_bias = bias is not None
        return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "none", [], "")

    @staticmethod
    def backward(ctx, grad_out):
        x, weight = ctx.saved_tensors
        return _linear_backward(ctx, grad_out, x, weight)


# -- the custom-op form, for compiled graphs: inductor treats a custom op as an opaque call (no lowering to BLAS).
# Explicit schemas: this module's annotations are strings (``from __future__ import annotations``).
# oneDNN's linear copies an operand that is not contiguous (``aten::contiguous`` inside the call, unfused): the ops ask
# inductor for contiguous inputs, so that it writes the backward's transposes as its own (fused) kernels instead.
# (inductor's on-disk graph cache does not key on an op's tags: a graph cached before a tag changed keeps the old
# layouts -- slower, not wrong; a new ``compile_cache_dir`` compiles afresh.)
_CONTIGUOUS = (torch.Tag.needs_contiguous_strides,)


@torch.library.custom_op(
    "rllib_moeguide::onednn_mm_t", mutates_args=(), schema="(Tensor a, Tensor b_t) -> Tensor", tags=_CONTIGUOUS
)
def _mm_t_op(a: torch.Tensor, b_t: torch.Tensor) -> torch.Tensor:
    """``a @ b_t.T`` by oneDNN (a backward product of :func:`_linear_op`)."""
    return _matmul(a, b_t)


@_mm_t_op.register_fake
def _(a, b_t):
    return a.new_empty(a.shape[0], b_t.shape[0])


@torch.library.custom_op(
    "rllib_moeguide::onednn_linear",
    mutates_args=(),
    schema="(Tensor x, Tensor weight, Tensor? bias, bool relu) -> Tensor",
    tags=_CONTIGUOUS,
)
def _linear_op(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None, relu: bool) -> torch.Tensor:
    """``F.linear(x, weight, bias)``, with ReLU as the product's post-op if ``relu``, by oneDNN."""
    return torch.ops.mkldnn._linear_pointwise(x, weight, bias, "relu" if relu else "none", [], "")


@_linear_op.register_fake
def _(x, weight, bias, relu):
    return x.new_empty(x.shape[0], weight.shape[0])


def _linear_op_setup_context(ctx, inputs, output) -> None:
    x, weight, bias, relu = inputs
    ctx.save_for_backward(x, weight, output if relu else None)
    ctx.relu = relu
    ctx.has_bias = bias is not None


def _linear_op_backward(ctx, grad_out):
    x, weight, y = ctx.saved_tensors
    if ctx.relu:
        grad_out = torch.ops.aten.threshold_backward(grad_out, y, 0)
    return (*_linear_backward(ctx, grad_out, x, weight, _mm_t_op), None)  # no gradient for ``relu``


_linear_op.register_autograd(_linear_op_backward, setup_context=_linear_op_setup_context)


def onednn_linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """``F.linear(x, weight, bias)`` with oneDNN's GEMMs, forward and backward, for float32 2-D CPU inputs (the
    custom op inside ``torch.compile``, the autograd function eagerly); ``F.linear`` for anything else."""
    if _takes(x, weight):
        if torch.compiler.is_compiling():
            return _linear_op(x, weight, bias, False)
        return _OneDNNLinearFunction.apply(x, weight, bias)
    return F.linear(x, weight, bias)


class _OneDNNLinearReLUFunction(torch.autograd.Function):
    """relu(x W^T + b) as one oneDNN call (ReLU as the GEMM's post-op); backward: ReLU's mask from the output, then
    the linear layer's two products."""

    @staticmethod
    def forward(ctx, x, weight, bias):
        y = torch.ops.mkldnn._linear_pointwise(x, weight, bias, "relu", [], "")
        ctx.save_for_backward(x, weight, y)
        ctx.has_bias = bias is not None
        return y

    @staticmethod
    def backward(ctx, grad_out):
        x, weight, y = ctx.saved_tensors
        grad_out = torch.ops.aten.threshold_backward(grad_out, y, 0)  # relu's backward, as torch writes it
        return _linear_backward(ctx, grad_out, x, weight)


def onednn_linear_relu(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor | None) -> torch.Tensor:
    """``relu(F.linear(x, weight, bias))`` in one oneDNN call (and its backward) where :func:`onednn_linear` would
    use oneDNN; the two ops otherwise."""
    if _takes(x, weight):
        if torch.compiler.is_compiling():
            return _linear_op(x, weight, bias, True)
        return _OneDNNLinearReLUFunction.apply(x, weight, bias)
    return torch.relu(F.linear(x, weight, bias))


class OneDNNLinear(nn.Linear):
    """``nn.Linear`` whose GEMMs are oneDNN's (:func:`onednn_linear`); the same parameters and ``state_dict``."""

    def forward(self, input: torch.Tensor) -> torch.Tensor:
        return onednn_linear(input, self.weight, self.bias)


def use_onednn(module: nn.Module, min_features: int = MIN_FEATURES) -> int:
    """Turn every float32 CPU ``nn.Linear`` of ``module`` with at least ``min_features`` input and output features
    into :class:`OneDNNLinear`, in place (parameters, ``state_dict`` and hooks untouched); returns how many."""
    converted = 0
    for layer in module.modules():
        if (
            type(layer) is nn.Linear
            and layer.in_features >= min_features
            and layer.out_features >= min_features
            and layer.weight.dtype == torch.float32
            and layer.weight.device.type == "cpu"
        ):
            layer.__class__ = OneDNNLinear
            converted += 1
    return converted
