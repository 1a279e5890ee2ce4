"""Adam for behaviour cloning: torch's fused CPU kernel without `torch.optim`'s per-step Python.

`torch.optim.Adam(fused=True)` spends ~90% of its step in Python bookkeeping (regrouping the
tensors by device and dtype, hooks, capture checks), not in the one fused kernel: measured
0.43 ms of Python around a 0.05 ms kernel per step, a quarter of an MLP's batch. This optimizer
calls the same kernel (`torch._fused_adam_`, the op that `torch.optim.Adam(fused=True)` calls)
on lists it builds once, so its updates are bit-identical to torch's (a test checks that).

Semantics kept from `torch.optim.Adam`: a parameter whose gradient is None after backward is
skipped that step (its moments and step count stay put); one learning rate per group.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import torch
from torch import nn

BETAS = (0.9, 0.999)
EPS = 1e-8


class _Group:
    """Parameters sharing one learning rate, with their Adam state."""

    def __init__(self, params: Sequence[nn.Parameter], lr: float) -> None:
        self.params = list(params)
        self.lr = float(lr)
        self.exp_avgs = [torch.zeros_like(p, memory_format=torch.preserve_format)
                         for p in self.params]
        self.exp_avg_sqs = [torch.zeros_like(p, memory_format=torch.preserve_format)
                            for p in self.params]
        # float32 step counters, as torch keeps them for the fused kernel
        self.steps = [torch.zeros((), dtype=torch.float32) for _ in self.params]

    def step(self, grads: Sequence[torch.Tensor | None] | None = None) -> None:
        if grads is None:
            grads = [p.grad for p in self.params]
        present = [g for g in grads if g is not None]
        params: list[torch.Tensor]  # the Parameters, as the fused kernel's list of tensors
        if len(present) == len(grads):
            params, exp_avgs, exp_avg_sqs, steps = (list(self.params), self.exp_avgs,
                                                    self.exp_avg_sqs, self.steps)
        else:
            keep = [i for i, g in enumerate(grads) if g is not None]
            if not keep:
                return
            params = [self.params[i] for i in keep]
            exp_avgs = [self.exp_avgs[i] for i in keep]
            exp_avg_sqs = [self.exp_avg_sqs[i] for i in keep]
            steps = [self.steps[i] for i in keep]
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(params, present, exp_avgs, exp_avg_sqs, [], steps, lr=self.lr,
                           beta1=BETAS[0], beta2=BETAS[1], weight_decay=0.0, eps=EPS,
                           amsgrad=False, maximize=False)


class LeanAdam:
    """Adam (betas 0.9/0.999, eps 1e-8, no weight decay) for float32 CPU parameters.

    `groups` is a list of (parameters, learning rate); parameters that need no gradient are
    left out.
    """

    def __init__(self, groups: Iterable[tuple[Iterable[nn.Parameter], float]]) -> None:
        self.groups = []
        for params, lr in groups:
            trainable = [p for p in params if p.requires_grad]
            for p in trainable:
                if p.dtype != torch.float32 or p.device.type != "cpu":
                    raise ValueError(f"LeanAdam takes float32 CPU parameters, not "
                                     f"{p.dtype} on {p.device}.")
            if trainable:
                self.groups.append(_Group(trainable, lr))

    @property
    def params(self) -> list[nn.Parameter]:
        """The parameters it trains, group after group: the order `step(grads)` expects."""
        return [p for group in self.groups for p in group.params]

    def zero_grad(self) -> None:
        for group in self.groups:
            for p in group.params:
                p.grad = None

    def step(self, grads: Sequence[torch.Tensor | None] | None = None) -> None:
        """One update from each parameter's `.grad`, or from `grads` (aligned with `params`)."""
        if grads is None:
            for group in self.groups:
                group.step()
            return
        start = 0
        for group in self.groups:
            end = start + len(group.params)
            group.step(grads[start:end])
            start = end
