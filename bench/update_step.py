"""What one SAC update costs on this CPU, written several ways, in one process: where SBX's update lead comes from.

    python bench/update_step.py [--part update|optimizer|memory|gemm|profile] [--rounds 5] [--updates 200] [--no-write]
      [--note TEXT]

The maths of every variant is the bare torch loop's update in ``bench/throughput.py`` (Hopper-v5's sizes: 11
observation and 3 action features, batch 256, 2 x 256 ReLU actor and twin critics on concat(obs, action), Adam lr
3e-4, tau 0.005, gamma 0.99, automatic entropy): the twin-Q loss and its step, the actor loss and its step, the alpha
loss and its step, the Polyak update of the target critics. Random batches (the update's cost does not depend on the
data). Variants:

* ``eager``: torch as the bare loop writes it (Adam's default foreach implementation);
* ``eager, fused Adam``: the same with ``torch.optim.Adam(fused=True)`` (one kernel per parameter group);
* ``eager, fused Adam, oneDNN GEMMs``: the same with the networks' ``nn.Linear`` GEMMs (forward and both backward
  products) by oneDNN instead of torch's BLAS (``rllib_moeguide.rllib.fast.gemm.use_onednn``, what
  ``fast_path(gemm="onednn")`` does);
* ``compiled losses``: the losses and their backward passes in one ``torch.compile``-d function, Adam (fused, as the
  fast learner's) and the target update eager (what ``fast_path(compile=True)`` compiles today);
* ``compiled losses, oneDNN GEMMs``: the same with the products as oneDNN calls inductor cannot look into (the
  package's ``torch.library`` custom ops with their backward, what ``fast_path(compile=True, gemm="onednn")``
  compiles): whether compiling keeps the oneDNN gain and adds fusion (inductor's own training graphs call torch's
  BLAS);
* ``compiled step``: the whole update -- losses, backward, the three Adam steps and the target update -- in one
  ``torch.compile``-d function;
* ``compiled step, cpp_wrapper``: the same compiled with inductor's C++ wrapper (``torch._inductor.config.cpp_wrapper``:
  the kernels called from generated C++, not Python);
* ``compiled step, stacked critics``: the same with both critics (and both targets) as one stacked network
  (``torch.func.functional_call`` over ``stack_module_state``, ``vmap``-ed), the form SBX's critics take.

``--part optimizer`` times only what follows the backward pass -- the three Adam steps and the Polyak update, on
fixed gradients -- as torch's default Adam (``foreach``) eager, fused Adam eager (the fast learner's), and torch's
default Adam and the Polyak update in one ``torch.compile`` (what the ``compiled step`` variant adds to the compiled
losses); it writes the section "optimizer step variants".

``--part memory`` times the fast learner's form of the eager update (fused Adam) with glibc's allocator defaults
and with freed memory kept for reuse (``rllib_moeguide.similarity.memory.keep_freed_memory``, what
``fast_path(keep_freed_memory=True)`` applies), each in a fresh process per round (the setting is process-wide),
and counts the minor page faults per update; it writes the section "update step memory".

``--part gemm`` times the matrix products themselves, torch's BLAS (``torch.mm`` / ``F.linear``: MKL in torch's
wheels) against oneDNN (``rllib_moeguide.rllib.fast.gemm``: what ``fast_path(gemm="onednn")`` uses), on 1 and 2
threads: a 256 x 256 x 256 float32 product (GFLOP/s) and one linear layer's forward + backward at each of SAC's
Hopper shapes (batch 256: 14 -> 256, 256 -> 256, 256 -> 6, 256 -> 1); it writes the section "GEMM libraries
(VENDOR, ISA)", one per kind of CPU. The CPU's vendor and what ``MKL_VERBOSE`` says MKL dispatches to go with it: MKL
picks its kernels by vendor.

``--part profile`` says where the time of an update goes, for each variant given (default: ``eager, fused Adam,
oneDNN GEMMs`` and ``compiled losses, oneDNN GEMMs``, the fast learner's eager and compiled forms here): the median
ms per update over ``--rounds`` unprofiled rounds, then one round under torch's profiler split into the matrix
products' own time (oneDNN's and BLAS's kernels: ``mkldnn::_linear_pointwise``, ``aten::mm``/``addmm``/``bmm``...),
Adam's fused kernel, and the rest (every other op, inductor's generated kernels, Python and dispatch: the unprofiled
ms minus the first two); it writes the section "update step profile".

Each round times ``--updates`` updates of every variant (after a warm-up that compiles), in turn, the order rotated
per round; reported: the median ms per update over rounds and each variant's ratio to eager (median of per-round
ratios). Run it on an idle box; it writes the section "update step variants" of the speed page.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results import add_note_option, machine, write_section  # noqa: E402

OBS, ACT, BATCH, HIDDEN = 11, 3, 256, 256
GAMMA, TAU, LR = 0.99, 0.005, 3e-4
VARIANTS = (
    "eager",
    "eager, fused Adam",
    "eager, fused Adam, oneDNN GEMMs",
    "compiled losses",
    "compiled losses, oneDNN GEMMs",
    "compiled step",
    "compiled step, cpp_wrapper",
    "compiled step, stacked critics",
)
OPTIMIZER_VARIANTS = ("default Adam, eager", "fused Adam, eager", "default Adam, compiled")
MEMORY_VARIANTS = ("glibc defaults", "freed memory kept")
GEMM_SHAPES = ((OBS + ACT, HIDDEN), (HIDDEN, HIDDEN), (HIDDEN, 2 * ACT), (HIDDEN, 1))  # (in, out) per layer kind


def _mlp(nn, inp: int, out: int):
    return nn.Sequential(
        nn.Linear(inp, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, HIDDEN), nn.ReLU(), nn.Linear(HIDDEN, out)
    )


class Update:
    """SAC's update on fixed-size random batches, in one of :data:`VARIANTS`."""

    def __init__(self, variant: str, seed: int = 0) -> None:
        import torch
        from torch import nn

        self.torch, self.variant = torch, variant
        torch.manual_seed(seed)
        self.actor = _mlp(nn, OBS, 2 * ACT)
        self.critics = [_mlp(nn, OBS + ACT, 1) for _ in range(2)]
        self.targets = [_mlp(nn, OBS + ACT, 1) for _ in range(2)]
        for critic, target in zip(self.critics, self.targets):
            target.load_state_dict(critic.state_dict())
            target.requires_grad_(False)
        self.log_alpha = torch.zeros(1, requires_grad=True)
        self.losses = self._losses_backward  # compiled alone in "compiled losses"
        # The fast learner's Adam is fused (so "compiled losses" is its form); the compiled step compiles the default.
        fused = {"fused": True} if variant.startswith(("eager, fused Adam", "compiled losses")) else {}
        if variant.endswith("oneDNN GEMMs"):  # what fast_path(gemm="onednn") does to the learner's networks
            # (compiled: its products are the package's custom ops, which inductor keeps as oneDNN calls)
            sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
            from rllib_moeguide.rllib.fast.gemm import use_onednn

            for net in (self.actor, *self.critics, *self.targets):
                use_onednn(net)
        self.q_opt = torch.optim.Adam([p for c in self.critics for p in c.parameters()], lr=LR, **fused)
        self.pi_opt = torch.optim.Adam(self.actor.parameters(), lr=LR, **fused)
        self.a_opt = torch.optim.Adam([self.log_alpha], lr=LR, **fused)
        self.batch = (
            torch.randn(BATCH, OBS),
            torch.rand(BATCH, ACT) * 2 - 1,
            torch.randn(BATCH),
            torch.randn(BATCH, OBS),
            torch.zeros(BATCH),
        )
        if variant.startswith("compiled losses"):
            self.losses = torch.compile(self._losses_backward)
        if variant.endswith("stacked critics"):
            self._stack()
        if variant == "compiled step, cpp_wrapper":
            import torch._inductor.config as inductor_config

            with inductor_config.patch(cpp_wrapper=True):
                self.step = torch.compile(self._step)
                self.step()  # compiles now, under the patch (compiling is lazy)
        else:
            self.step = torch.compile(self._step) if variant.startswith("compiled step") else self._step

    # -- the maths
    def _policy(self, obs):
        torch = self.torch
        mean, log_std = self.actor(obs).chunk(2, -1)
        log_std = log_std.clamp(-20, 2)
        u = mean + log_std.exp() * torch.randn_like(mean)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - (2 * (math.log(2) - u - torch.nn.functional.softplus(-2 * u))).sum(-1)
        return torch.tanh(u), logp

    def _q(self, nets, x):
        if hasattr(self, "stacked"):  # both networks at once, over stacked weights
            params, buffers, base = self.stacked if nets is self.critics else self.stacked_targets
            return self.torch.vmap(lambda p, b: self.torch.func.functional_call(base, (p, b), (x,)))(params, buffers)
        return self.torch.stack([net(x) for net in nets])

    def _losses_backward(self):
        torch = self.torch
        o, a, r, o2, d = self.batch
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            a2, logp2 = self._policy(o2)
            q_next = self._q(self.targets, torch.cat([o2, a2], -1)).min(0).values.squeeze(-1)
            target = r + GAMMA * (1 - d) * (q_next - alpha * logp2)
        q = self._q(self.critics, torch.cat([o, a], -1)).squeeze(-1)
        q_loss = sum(torch.nn.functional.huber_loss(q[i], target) for i in range(2))
        q_loss.backward()
        pi, logp = self._policy(o)
        q_pi = self._q(self.critics, torch.cat([o, pi], -1)).min(0).values.squeeze(-1)
        pi_loss = (alpha * logp - q_pi).mean()
        critic_grads = [p.grad.clone() for p in self._critic_params()]  # the actor loss must not step the critics
        pi_loss.backward()
        for p, g in zip(self._critic_params(), critic_grads):
            p.grad.copy_(g)
        a_loss = -(self.log_alpha * (logp.detach() - float(ACT))).mean()
        a_loss.backward()
        return q_loss.detach(), pi_loss.detach()

    def _critic_params(self):
        if hasattr(self, "stacked"):
            return list(self.stacked[0].values())
        return [p for c in self.critics for p in c.parameters()]

    def _apply(self):
        for opt in (self.q_opt, self.pi_opt, self.a_opt):
            opt.step()
        with self.torch.no_grad():
            sources, dests = self._critic_params(), self._target_params()
            self.torch._foreach_lerp_(dests, sources, TAU)

    def _target_params(self):
        if hasattr(self, "stacked"):
            return list(self.stacked_targets[0].values())
        return [p for t in self.targets for p in t.parameters()]

    def _step(self):
        for opt in (self.q_opt, self.pi_opt, self.a_opt):
            opt.zero_grad(set_to_none=False)
        out = self.losses()
        self._apply()
        return out

    def _stack(self):
        import copy

        torch = self.torch
        params, buffers = torch.func.stack_module_state(self.critics)
        tparams, tbuffers = torch.func.stack_module_state(self.targets)
        base = copy.deepcopy(self.critics[0]).to("meta")
        params = {k: v.detach().requires_grad_(True) for k, v in params.items()}
        tparams = {k: v.detach() for k, v in tparams.items()}
        self.stacked, self.stacked_targets = (params, buffers, base), (tparams, tbuffers, base)
        self.q_opt = torch.optim.Adam(list(params.values()), lr=LR)

    def __call__(self, updates: int) -> float:
        """Seconds for ``updates`` updates."""
        start = time.perf_counter()
        for _ in range(updates):
            self.step()
        return time.perf_counter() - start


class OptimizerStep:
    """The three Adam steps and the Polyak update of SAC's update on fixed gradients, in one of
    :data:`OPTIMIZER_VARIANTS`."""

    def __init__(self, variant: str, seed: int = 0) -> None:
        import torch
        from torch import nn

        torch.manual_seed(seed)
        actor = _mlp(nn, OBS, 2 * ACT)
        critics, targets = [_mlp(nn, OBS + ACT, 1) for _ in range(2)], [_mlp(nn, OBS + ACT, 1) for _ in range(2)]
        groups = [list(actor.parameters()), [p for c in critics for p in c.parameters()], [torch.zeros(1)]]
        kind = {"fused": True} if variant.startswith("fused") else {"foreach": True}
        for group in groups:
            for p in group:
                p.requires_grad_(True)
                p.grad = torch.randn_like(p) * 1e-3
        self.optimizers = [torch.optim.Adam(group, lr=LR, **kind) for group in groups]
        self.targets = [p.data for t in targets for p in t.parameters()]
        self.mains = [p.data for c in critics for p in c.parameters()]
        self.torch = torch
        self.step = torch.compile(self._step) if variant.endswith("compiled") else self._step

    def _step(self) -> None:
        for optimizer in self.optimizers:
            optimizer.step()
        self.torch._foreach_lerp_(self.targets, self.mains, TAU)

    def __call__(self, updates: int) -> float:
        """Seconds for ``updates`` steps."""
        start = time.perf_counter()
        for _ in range(updates):
            self.step()
        return time.perf_counter() - start


def memory_child(variant: str, updates: int) -> int:
    """One ``--part memory`` measurement in this fresh process: prints ``{"ms": ..., "faults": ...}`` per update."""
    import json
    import resource

    if variant == "freed memory kept":
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        from rllib_moeguide.similarity.memory import keep_freed_memory

        if not keep_freed_memory():
            raise SystemExit("keep_freed_memory() did not apply here (not glibc, or RLLIB_MOEGUIDE_MALLOPT=0)")
    update = Update("eager, fused Adam")
    update(20)  # warm-up
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    seconds = update(updates)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    print(json.dumps({"ms": 1e3 * seconds / updates, "faults": faults / updates}))
    return 0


def memory_rounds(args) -> tuple[dict, dict]:
    """ms and faults per update of every memory variant, a fresh process each, rounds interleaved."""
    from results import run_child

    ms, faults = {name: [] for name in MEMORY_VARIANTS}, {name: [] for name in MEMORY_VARIANTS}
    os.environ.pop("RLLIB_MOEGUIDE_MALLOPT", None)  # the children: glibc defaults only where the variant says so
    for round_ in range(args.rounds):
        order = MEMORY_VARIANTS if round_ % 2 == 0 else MEMORY_VARIANTS[::-1]
        for name in order:
            out = run_child(__file__, ["--memory-child", name, "--updates", args.updates], name)
            ms[name].append(out["ms"])
            faults[name].append(out["faults"])
        print(
            f"round {round_ + 1}/{args.rounds}: "
            + ", ".join(f"{n} {ms[n][-1]:.2f} ms ({faults[n][-1]:.0f} faults)" for n in MEMORY_VARIANTS),
            flush=True,
        )
    return ms, faults


def _per_call_ms(function, calls: int) -> float:
    for _ in range(max(10, calls // 20)):
        function()
    start = time.perf_counter()
    for _ in range(calls):
        function()
    return 1e3 * (time.perf_counter() - start) / calls


def gemm_rows(rounds: int, calls: int) -> list[tuple[str, int, str, list[float]]]:
    """(what, threads, library, ms per call per round) for the 256^3 product and each layer's forward + backward."""
    import torch
    import torch.nn.functional as F

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from rllib_moeguide.rllib.fast.gemm import onednn_linear

    torch.manual_seed(0)
    a, b = torch.randn(HIDDEN, HIDDEN), torch.randn(HIDDEN, HIDDEN)
    cases = {("mm 256 x 256 x 256", "torch's BLAS"): lambda: torch.mm(a, b)}
    cases[("mm 256 x 256 x 256", "oneDNN")] = lambda: onednn_linear(a, b, None)
    for inp, out in GEMM_SHAPES:
        x = torch.randn(BATCH, inp, requires_grad=True)
        w, bias = torch.randn(out, inp, requires_grad=True), torch.randn(out, requires_grad=True)
        for library, linear in (("torch's BLAS", F.linear), ("oneDNN", onednn_linear)):

            def step(x=x, w=w, bias=bias, linear=linear):
                linear(x, w, bias).sum().backward()

            cases[(f"linear {inp} -> {out}, forward + backward", library)] = step
    previous = torch.get_num_threads()
    times = {(what, threads, library): [] for (what, library) in cases for threads in (1, 2)}
    try:
        for round_ in range(rounds):
            for threads in (1, 2) if round_ % 2 == 0 else (2, 1):
                torch.set_num_threads(threads)
                for (what, library), function in cases.items():
                    times[(what, threads, library)].append(_per_call_ms(function, calls))
            print(f"gemm round {round_ + 1}/{rounds} done", flush=True)
    finally:
        torch.set_num_threads(previous)
    return [(what, threads, library, ms) for (what, threads, library), ms in times.items()]


def mkl_dispatch() -> str:
    """What MKL says it dispatches to on this CPU (its ``MKL_VERBOSE`` header), or why that is not known."""
    import subprocess

    code = "import torch; torch.mm(torch.ones(64, 64), torch.ones(64, 64))"
    out = subprocess.run(
        [sys.executable, "-c", code], env={**os.environ, "MKL_VERBOSE": "1"}, capture_output=True, text=True
    ).stdout
    header = next((line for line in out.splitlines() if line.startswith("MKL_VERBOSE oneMKL")), "")
    return header.split(" for ", 1)[-1].split(",")[0].strip() if header else "no MKL_VERBOSE output (not MKL?)"


def jax_matmul_line(calls: int) -> str:
    """JAX's 256^3 product on this CPU, measured in the SBX row's virtualenv (bench/sbx_sac.py --matmul), or why not."""
    from results import run_child
    from throughput_vs_sb3 import sbx_python

    python = sbx_python()
    if not os.path.isfile(python):
        return "JAX's product: not measured (no .venv-sbx: `python bench/throughput_vs_sb3.py --setup-sbx`)."

    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "sbx_sac.py")
    result = run_child(script, ["--matmul", max(calls, 100)], "update_step --part gemm: JAX's product", python=python)
    flop = 2 * HIDDEN**3

    def rate(us: float) -> str:
        return f"{us:.1f} µs, {flop / us / 1e3:.0f} GFLOP/s"

    return (
        f"JAX {result['jax']} (XLA's CPU backend, its own threads; `.venv-sbx`, bench/sbx_sac.py --matmul) on the same "
        f"256 x 256 x 256 float32 product: {rate(result['single_us'])} as one jitted call, "
        f"{rate(result['chained_us'])} per product chained inside one executable (no dispatch between them)."
    )


def gemm_main(args) -> int:
    import torch

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from rllib_moeguide.rllib.fast.gemm import _cpu_flags, onednn_available, resolve_gemm

    if not onednn_available():
        raise SystemExit(
            "--part gemm: this torch build has no oneDNN linear kernel (torch.ops.mkldnn._linear_pointwise)"
        )
    rows = gemm_rows(args.rounds, args.updates)
    by_key = {(what, threads, library): ms for what, threads, library, ms in rows}
    lines = [
        "| product | threads | torch's BLAS ms | oneDNN ms | oneDNN speed-up (median of per-round ratios) |",
        "|---|---:|---:|---:|---:|",
    ]
    for what, threads, library, _ in rows:
        if library != "oneDNN":
            continue
        blas, dnn = by_key[(what, threads, "torch's BLAS")], by_key[(what, threads, "oneDNN")]
        ratio = statistics.median(x / y for x, y in zip(blas, dnn))
        label = what
        if what.startswith("mm"):
            flop = 2 * HIDDEN**3
            label += (
                f" ({flop / statistics.median(blas) / 1e6:.0f} vs {flop / statistics.median(dnn) / 1e6:.0f} GFLOP/s)"
            )
        lines.append(
            f"| {label} | {threads} | {statistics.median(blas):.4f} | {statistics.median(dnn):.4f} | {ratio:.2f}x |"
        )
    vendor, flags = _cpu_flags()
    isa = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "neither AVX2 nor AVX-512"
    table = "\n".join(lines) + "\n\n" + jax_matmul_line(args.updates)
    print(table)
    if not args.no_write:
        body = (
            f"Matrix products at SAC's Hopper-v5 sizes (batch {BATCH}), torch's BLAS (`torch.mm`, `F.linear`) against "
            "oneDNN (`rllib_moeguide.rllib.fast.gemm.onednn_linear`: forward and both backward products), "
            f"{args.rounds} rounds of {args.updates} calls each, thread counts alternated per round; torch "
            f"{torch.__version__}; CPU vendor {vendor or 'unknown'} with {isa}; MKL dispatches to: {mkl_dispatch()}; "
            f"`fast_path(gemm='auto')` here: {resolve_gemm('auto')}. A speed-up above 1: oneDNN faster.\n\n{table}"
        )
        # One section per kind of CPU (vendor and vector width), so a run on one kind leaves the others' figures.
        write_section(f"GEMM libraries ({vendor or 'unknown vendor'}, {isa})", body, notes=args.note)
    return 0


def timed_rounds(variants: list[str], build, rounds: int, updates: int) -> tuple[dict, dict[str, list[float]]]:
    """Build and warm up each variant (``build(name)``: a callable timing N updates), then ``rounds`` rounds of
    ``updates`` updates of every variant, the order rotated per round; returns the built variants and the ms per
    update of each round, by variant."""
    built = {}
    for name in variants:
        start = time.perf_counter()
        built[name] = build(name)
        built[name](20)  # warm-up: compiles the compiled variants
        print(f"{name}: built and warmed up in {time.perf_counter() - start:.1f} s", flush=True)
    ms: dict[str, list[float]] = {name: [] for name in variants}
    for round_ in range(rounds):
        for name in variants[round_ % len(variants) :] + variants[: round_ % len(variants)]:
            ms[name].append(1e3 * built[name](updates) / updates)
        print(f"round {round_ + 1}/{rounds}: " + ", ".join(f"{n} {ms[n][-1]:.2f} ms" for n in variants), flush=True)
    return built, ms


#: Profiler keys of the matrix products' kernels (their self time is the product; a custom op's own is dispatch).
PRODUCT_KEYS = ("mkldnn::_linear_pointwise", "aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm", "aten::addmm_")
PROFILE_VARIANTS = ("eager, fused Adam, oneDNN GEMMs", "compiled losses, oneDNN GEMMs")


def profile_split(update, updates: int) -> dict[str, float]:
    """ms per update under torch's profiler: the products' self time, Adam's fused kernel's, all ops' self time."""
    import torch

    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        update(updates)
    events = prof.key_averages()
    total = sum(e.self_cpu_time_total for e in events)
    products = sum(e.self_cpu_time_total for e in events if e.key in PRODUCT_KEYS)
    adam = sum(e.self_cpu_time_total for e in events if e.key.startswith("aten::_fused_adam"))
    return {"products": products / 1e3 / updates, "adam": adam / 1e3 / updates, "ops": total / 1e3 / updates}


def profile_main(args) -> int:
    variants = args.only or list(PROFILE_VARIANTS)
    updates, ms = timed_rounds(variants, Update, args.rounds, args.updates)
    lines = [
        "| variant | ms per update (unprofiled, median) | matrix products ms | Adam (fused kernel) ms | the rest ms "
        "| products' share |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for name in variants:
        split, wall = profile_split(updates[name], args.updates), statistics.median(ms[name])
        rest = wall - split["products"] - split["adam"]
        lines.append(
            f"| {name} | {wall:.2f} | {split['products']:.2f} | {split['adam']:.2f} | {rest:.2f} | "
            f"{split['products'] / wall:.0%} |"
        )
        print(f"{name}: profiled op self time {split['ops']:.2f} ms per update (wall {wall:.2f})", flush=True)
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        body = (
            f"Where one SAC update's time goes (bench/throughput.py's bare-loop maths at Hopper-v5's sizes, batch "
            f"{BATCH}, 2 x {HIDDEN} nets): the median ms per update over {args.rounds} unprofiled rounds of "
            f"{args.updates}, then {args.updates} updates under torch's profiler for the split -- the matrix "
            "products' own kernel time, Adam's fused kernel, and the rest (the unprofiled ms minus both: every other "
            "op, inductor's generated kernels, Python and dispatch). The profiler adds a little to each op, so the "
            f"products' ms are an upper bound. Machine: {machine()}.\n\n{table}"
        )
        write_section("update step profile", body, notes=args.note)
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--part",
        choices=("update", "optimizer", "memory", "gemm", "profile"),
        default="update",
        help="update: the whole update's variants; optimizer: only the Adam steps and the Polyak update; memory: the "
        "update with glibc's defaults vs freed memory kept (fresh processes); gemm: torch's BLAS vs oneDNN products "
        "(--updates: calls per product per round); profile: where an update's time goes (products, Adam, the rest)",
    )
    parser.add_argument("--memory-child", choices=MEMORY_VARIANTS, help=argparse.SUPPRESS)
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds (every variant once per round)")
    parser.add_argument("--updates", type=int, default=200, help="updates per variant per round")
    parser.add_argument(
        "--only",
        action="append",
        choices=VARIANTS + OPTIMIZER_VARIANTS,
        help="run only these variants (repeatable; of the --part chosen)",
    )
    parser.add_argument("--no-write", action="store_true", help="print only")
    add_note_option(parser)
    args = parser.parse_args()
    if args.rounds < 1 or args.updates < 1:
        parser.error(f"--rounds {args.rounds} / --updates {args.updates}: both must be >= 1")
    if args.memory_child:
        return memory_child(args.memory_child, args.updates)
    if args.part == "memory":
        return memory_main(args)
    if args.part == "gemm":
        return gemm_main(args)
    part_variants, build = (
        (VARIANTS, Update) if args.part in ("update", "profile") else (OPTIMIZER_VARIANTS, OptimizerStep)
    )
    wrong = [name for name in args.only or () if name not in part_variants]
    if wrong:
        parser.error(f"--only {wrong[0]!r} is not a variant of --part {args.part} (those: {', '.join(part_variants)})")
    if args.part == "profile":
        return profile_main(args)
    variants = args.only or list(part_variants)
    _, ms = timed_rounds(variants, build, args.rounds, args.updates)
    base = variants[0] if part_variants[0] not in variants else part_variants[0]
    lines = [
        f"| variant | median ms per update | vs {base} (median of per-round ratios) | per round (ms) |",
        "|---|---:|---:|---|",
    ]
    for name in variants:
        ratio = statistics.median(b / m for b, m in zip(ms[base], ms[name]))
        lines.append(
            f"| {name} | {statistics.median(ms[name]):.2f} | {ratio:.3f}x | {', '.join(f'{v:.2f}' for v in ms[name])} |"
        )
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        what = (
            "SAC's update (bench/throughput.py's bare-loop maths)"
            if args.part == "update"
            else "The three Adam steps and the Polyak update of SAC's update (fixed gradients)"
        )
        body = (
            f"{what} at Hopper-v5's sizes, batch {BATCH}, 2 x {HIDDEN} nets, {args.rounds} rounds of {args.updates} "
            f"per variant in one process, order rotated per round; machine: {machine()}. A ratio above 1: faster "
            f"than {base}.\n\n{table}"
        )
        write_section(f"{'update' if args.part == 'update' else 'optimizer'} step variants", body, notes=args.note)
    return 0


def memory_main(args) -> int:
    ms, faults = memory_rounds(args)
    base = MEMORY_VARIANTS[0]
    lines = [
        f"| allocator | median ms per update | vs {base} (median of per-round ratios) | minor page faults per update "
        "(median) | per round (ms) |",
        "|---|---:|---:|---:|---|",
    ]
    for name in MEMORY_VARIANTS:
        ratio = statistics.median(b / m for b, m in zip(ms[base], ms[name]))
        lines.append(
            f"| {name} | {statistics.median(ms[name]):.2f} | {ratio:.3f}x | {statistics.median(faults[name]):.0f} | "
            f"{', '.join(f'{v:.2f}' for v in ms[name])} |"
        )
    table = "\n".join(lines)
    print(table)
    if not args.no_write:
        body = (
            f"SAC's update (eager, fused Adam: the fast learner's form) at Hopper-v5's sizes, batch {BATCH}, 2 x "
            f"{HIDDEN} nets, {args.updates} updates per process after 20 of warm-up, a fresh process per variant and "
            f"round ({args.rounds} rounds, order alternated); machine: {machine()}. `freed memory kept`: glibc's trim "
            "and mmap thresholds raised (`keep_freed_memory()`, what `fast_path(keep_freed_memory=True)` applies). "
            f"A ratio above 1: faster than {base}.\n\n{table}"
        )
        write_section("update step memory", body, notes=args.note)
    return 0


if __name__ == "__main__":
    sys.exit(main())
