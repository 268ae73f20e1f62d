"""The fast learner's GEMM choice (rllib_moeguide.rllib.fast.gemm): oneDNN's linear equals nn.Linear up to rounding,
forward and backward, converts only what it should, and 'auto' follows the CPU."""

from __future__ import annotations

import shutil

import pytest
import torch
from torch import nn

from rllib_moeguide.rllib.fast import gemm
from rllib_moeguide.rllib.fast.gemm import OneDNNLinear, onednn_linear, onednn_linear_relu, resolve_gemm, use_onednn

needs_onednn = pytest.mark.skipif(not gemm.onednn_available(), reason="this torch build has no oneDNN linear kernel")


def _grads(layer: nn.Module, x: torch.Tensor) -> tuple[torch.Tensor, ...]:
    x = x.clone().requires_grad_(True)
    layer.zero_grad(set_to_none=True)
    y = layer(x)
    (y * torch.linspace(-1, 1, y.numel()).reshape(y.shape)).sum().backward()
    return y.detach(), x.grad, layer.weight.grad, layer.bias.grad


@needs_onednn
@pytest.mark.parametrize("shape", [(256, 14, 256), (256, 256, 256), (7, 256, 6), (1, 11, 256)])
def test_onednn_linear_matches_nn_linear_forward_and_backward(shape):
    batch, inp, out = shape
    torch.manual_seed(0)
    layer = nn.Linear(inp, out)
    x = torch.randn(batch, inp)
    expected = _grads(layer, x)
    layer.__class__ = OneDNNLinear
    actual = _grads(layer, x)
    for name, a, b in zip(("output", "grad x", "grad weight", "grad bias"), actual, expected):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5, msg=name)


@needs_onednn
def test_detached_weights_get_no_gradient_and_the_input_gradient_is_right():
    """The actor's q through the critics with detached weights (the fast module's form): gradient to the input only."""
    torch.manual_seed(1)
    layer = nn.Linear(32, 32)
    x = torch.randn(16, 32, requires_grad=True)
    onednn_linear(x, layer.weight.detach(), layer.bias.detach()).sum().backward()
    assert layer.weight.grad is None and layer.bias.grad is None
    torch.testing.assert_close(x.grad, layer.weight.detach().sum(0).expand(16, 32), rtol=1e-5, atol=1e-5)


def test_inputs_onednn_does_not_take_run_torchs_own_linear():
    torch.manual_seed(2)
    w, b = torch.randn(8, 16), torch.randn(8)
    for x in (torch.randn(3, 5, 16), torch.randn(4, 16, dtype=torch.float64)):
        assert torch.equal(
            onednn_linear(x, w.to(x.dtype), b.to(x.dtype)), nn.functional.linear(x, w.to(x.dtype), b.to(x.dtype))
        )


def test_use_onednn_converts_the_large_float_layers_and_keeps_parameters_and_state_dict():
    torch.manual_seed(3)
    net = nn.Sequential(nn.Linear(14, 256), nn.ReLU(), nn.Linear(256, 256), nn.ReLU(), nn.Linear(256, 1))
    net.append(nn.Linear(1, 4).double())
    before = {k: v.clone() for k, v in net.state_dict().items()}
    params = [id(p) for p in net.parameters()]
    assert use_onednn(net) == 2
    assert [type(m).__name__ for m in net] == ["OneDNNLinear", "ReLU", "OneDNNLinear", "ReLU", "Linear", "Linear"]
    assert all(isinstance(m, nn.Linear) for m in net[::2])
    assert [id(p) for p in net.parameters()] == params  # optimizers built before keep stepping the same tensors
    after = net.state_dict()
    assert after.keys() == before.keys() and all(torch.equal(after[k], before[k]) for k in before)
    assert use_onednn(net) == 0  # already converted


@pytest.mark.parametrize(
    "vendor, flags, expected",
    [
        ("AuthenticAMD", {"avx2", "avx512f"}, "onednn"),  # MKL's generic path on an AVX-512 CPU
        ("AuthenticAMD", {"avx2"}, "blas"),  # not measured: torch's own
        ("GenuineIntel", {"avx2", "avx512f"}, "blas"),  # MKL's AVX-512 kernels
        ("", set(), "blas"),  # no /proc/cpuinfo
    ],
)
def test_auto_follows_the_cpu(monkeypatch, vendor, flags, expected):
    monkeypatch.setattr(gemm, "_cpu_flags", lambda: (vendor, flags))
    monkeypatch.setattr(gemm, "onednn_available", lambda: True)
    monkeypatch.delenv("RLLIB_MOEGUIDE_GEMM", raising=False)
    gemm.auto_gemm.cache_clear()
    try:
        assert resolve_gemm("auto") == expected
        assert resolve_gemm("blas") == "blas" and resolve_gemm("onednn") == "onednn"
        monkeypatch.setenv("RLLIB_MOEGUIDE_GEMM", "blas")
        assert resolve_gemm("auto") == "blas"  # the environment variable overrides 'auto' only
        assert resolve_gemm("onednn") == "onednn"
    finally:
        gemm.auto_gemm.cache_clear()


def test_cpu_flags_read_this_machine():
    vendor, flags = gemm._cpu_flags()
    assert isinstance(vendor, str) and isinstance(flags, set)
    if vendor:  # Linux: every x86-64 CPU reports these
        assert "sse2" in flags or "fpu" in flags


def test_bad_values_are_refused_with_the_choices(monkeypatch):
    with pytest.raises(ValueError, match=r"fast_path\(gemm='mkl'\): must be one of 'auto', 'onednn', 'blas'"):
        resolve_gemm("mkl")
    monkeypatch.setattr(gemm, "onednn_available", lambda: False)
    with pytest.raises(ValueError, match=r"gemm='onednn'\): this torch build has no oneDNN"):
        resolve_gemm("onednn")


@needs_onednn
def test_linear_relu_in_one_call_matches_relu_of_nn_linear_forward_and_backward():
    torch.manual_seed(4)
    layer = nn.Linear(64, 48)
    x = torch.randn(32, 64)
    results = []
    for forward in (lambda x: torch.relu(layer(x)), lambda x: onednn_linear_relu(x, layer.weight, layer.bias)):
        xi = x.clone().requires_grad_(True)
        layer.zero_grad(set_to_none=True)
        y = forward(xi)
        (y * torch.linspace(-1, 1, y.numel()).reshape(y.shape)).sum().backward()
        results.append((y.detach(), xi.grad, layer.weight.grad, layer.bias.grad))
    expected, fused = results
    assert (expected[0] == 0).any() and (expected[0] > 0).any()  # some outputs clipped: the mask matters
    for name, a, b in zip(("output", "grad x", "grad weight", "grad bias"), fused, expected):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5, msg=name)


@needs_onednn
@pytest.mark.parametrize("relu", [False, True])
def test_the_custom_ops_pass_torchs_operator_checks(relu):
    """Schema, fake (meta) kernel and autograd registration of the form ``torch.compile`` sees (``torch.library``)."""
    torch.manual_seed(5)
    x, weight, bias = torch.randn(16, 24), torch.randn(32, 24), torch.randn(32)
    torch.library.opcheck(gemm._linear_op, (x.requires_grad_(True), weight.requires_grad_(True), bias, relu))
    torch.library.opcheck(gemm._mm_t_op, (torch.randn(16, 24), torch.randn(8, 24)))


@needs_onednn
@pytest.mark.skipif(
    shutil.which("g++") is None and shutil.which("c++") is None,
    reason="torch.compile's CPU backend needs a C++ compiler",
)
def test_compiled_linears_match_nn_linear_and_run_as_the_custom_ops():
    """Inside ``torch.compile`` the oneDNN products are the custom ops (opaque to inductor), with the same outputs and
    gradients as torch's own layers -- including the fast module's detached-weights pass."""
    torch.manual_seed(6)
    hidden, out = nn.Linear(14, 64), nn.Linear(64, 64)

    def net(x, linear_relu, linear, detach):
        w1, b1, w2, b2 = hidden.weight, hidden.bias, out.weight, out.bias
        if detach:
            w1, b1, w2, b2 = (t.detach() for t in (w1, b1, w2, b2))
        y = linear(linear_relu(x, w1, b1), w2, b2)
        return (y * torch.linspace(-1, 1, y.numel()).reshape(y.shape)).sum()

    compiled = torch.compile(net, fullgraph=True, dynamic=False)
    x = torch.randn(32, 14)
    for detach in (False, True):
        results = []
        for fn, linear_relu, linear in (
            (net, lambda x, w, b: torch.relu(nn.functional.linear(x, w, b)), nn.functional.linear),
            (compiled, onednn_linear_relu, onednn_linear),
        ):
            xi = x.clone().requires_grad_(True)
            for p in (*hidden.parameters(), *out.parameters()):
                p.grad = None
            with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
                fn(xi, linear_relu, linear, detach).backward()
            names = {e.key for e in prof.key_averages()}
            results.append((xi.grad, *(p.grad for p in (*hidden.parameters(), *out.parameters())), names))
        (*expected, _), (*actual, names) = results
        assert {"rllib_moeguide::onednn_linear", "rllib_moeguide::onednn_mm_t"} <= names, sorted(names)
        for name, a, b in zip(("grad x", "grad w1", "grad b1", "grad w2", "grad b2"), actual, expected):
            if detach and name != "grad x":
                assert a is None and b is None, name
            else:
                torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5, msg=name)
