"""One behaviour-cloning step as a flat list of aten calls: traced once, run without autograd.

Why: a structure's batch is ~300 small tensor operations (forward, MSE and backward) on tensors
of a few hundred values, and eager autograd spends more time recording and walking its graph
than computing. Tracing the whole step once with `make_fx` (over `torch.func.grad_and_value`)
yields the same aten calls eager autograd makes, in the same order; duplicates (CSE) and
multiplications by one are removed, and the rest is emitted as straight-line Python calling
torch's functions directly, run under inference mode. Same kernels, same inputs: the step is bit
for bit the eager one, at about 0.6x its time.

Safety: the trace runs on fake tensors, so code whose operations depend on data values
(`if speed > 0.5:`, `.item()`) cannot be traced and keeps eager autograd. Before it is used, the
compiled step is checked against eager autograd on the first batch: the loss and every gradient
must be equal bit for bit. Any failure raises `StepNotCompiled` with the reason; the trainer
then trains eagerly. The emitted source is ours (aten op names and literal constants from the
trace), never text from the structure's code.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import torch
from torch import fx, nn
from torch._ops import OpOverload

aten = torch.ops.aten
#: Binary aten ops emitted as Python operators (cheapest call path into torch).
INFIX = {aten.mul.Tensor: "*", aten.add.Tensor: "+", aten.sub.Tensor: "-",
         aten.div.Tensor: "/", aten.mul.Scalar: "*", aten.div.Scalar: "/"}
_ONE_OPS = (aten.mul.Tensor, aten.mul.Scalar, aten.div.Tensor, aten.div.Scalar)
_BUILTIN = type(torch.mul)


class StepNotCompiled(Exception):
    """The step could not be compiled (or did not match eager autograd); train eagerly."""


@dataclass
class CompiledStep:
    """`step(inputs, target)` -> (gradients aligned with `params`, loss), no autograd involved.

    A gradient is None where eager autograd gives none (the parameter does not reach the loss),
    so an optimizer skips it exactly as it would after `loss.backward()`.
    """

    run: Callable[..., Sequence[torch.Tensor]]
    params: list[torch.Tensor]
    constants: list[torch.Tensor]
    ops: int
    source: str
    gradless: frozenset[int] = field(default_factory=frozenset)

    def __call__(self, inputs: Sequence[torch.Tensor], target: torch.Tensor
                 ) -> tuple[list[torch.Tensor | None], torch.Tensor]:
        with torch.inference_mode():
            out = self.run(*self.params, *self.constants, *inputs, target)
        grads: list[torch.Tensor | None] = list(out[:-1])
        for index in self.gradless:
            grads[index] = None
        return grads, out[-1]


class _Call(nn.Module):
    """Makes `model.<method>` the forward that `functional_call` runs."""

    def __init__(self, model: nn.Module, method: str) -> None:
        super().__init__()
        self.model = model
        self.method = method

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        return getattr(self.model, self.method)(*inputs)


def compile_step(model: nn.Module, params: Sequence[nn.Parameter],
                 inputs: Sequence[torch.Tensor], target: torch.Tensor,
                 method: str = "forward") -> CompiledStep:
    """Compile MSE(model.<method>(*inputs), target) and its gradients w.r.t. `params`.

    `inputs` and `target` are an example batch (every batch must have the same shapes); the
    result is checked against eager autograd on it. Raises `StepNotCompiled` with the reason.
    """
    wrapper = _Call(model, method)
    by_id = {id(p): name for name, p in wrapper.named_parameters(remove_duplicate=False)}
    missing = [p for p in params if id(p) not in by_id]
    if missing:
        raise StepNotCompiled("some parameters to train are not the model's own")
    names = [by_id[id(p)] for p in params]
    trained = set(names)
    state = dict(wrapper.named_parameters(remove_duplicate=False))
    state.update(wrapper.named_buffers(remove_duplicate=False))
    const_names = [name for name in state if name not in trained]
    detached = [p.detach() for p in params]
    constants = [state[name].detach() for name in const_names]
    graph = _trace(wrapper, names, const_names, detached, constants, list(inputs), target)
    _drop_multiplications_by_one(graph)
    _eliminate_common_subexpressions(graph)
    graph.eliminate_dead_code()
    run, source = _emit(graph)
    ops = sum(1 for node in graph.nodes if node.op == "call_function")
    step = CompiledStep(run=run, params=detached, constants=constants, ops=ops, source=source)
    step.gradless = _check_against_eager(step, wrapper, params, inputs, target)
    return step


def _trace(wrapper: nn.Module, names: list[str], const_names: list[str],
           params: list[torch.Tensor], constants: list[torch.Tensor],
           inputs: list[torch.Tensor], target: torch.Tensor) -> fx.Graph:
    from torch.func import functional_call, functionalize, grad_and_value
    from torch.fx.experimental.proxy_tensor import make_fx

    def step(params: list[torch.Tensor], constants: list[torch.Tensor],
             inputs: list[torch.Tensor], target: torch.Tensor) -> list[torch.Tensor]:
        def loss_of(trainable: list[torch.Tensor]) -> torch.Tensor:
            state = dict(zip(names, trainable, strict=True))
            state.update(zip(const_names, constants, strict=True))
            out = functional_call(wrapper, state, tuple(inputs))
            return nn.functional.mse_loss(out, target)

        grads, loss = grad_and_value(loss_of)(params)
        return [*grads, loss]

    try:
        traced = make_fx(functionalize(step, remove="mutations"), tracing_mode="fake")(
            params, constants, inputs, target)
    except Exception as error:  # noqa: BLE001 - any trace failure means "train eagerly"
        raise StepNotCompiled(f"the step could not be traced ({_brief(error)})") from error
    return traced.graph  # its owning module holds the tensor constants get_attr nodes name


def _brief(error: BaseException) -> str:
    text = str(error).strip().splitlines()[0] if str(error).strip() else ""
    return f"{type(error).__name__}: {text[:160]}" if text else type(error).__name__


def _meta(node: Any) -> Any:
    return node.meta.get("val") if isinstance(node, fx.Node) else None


def _drop_multiplications_by_one(graph: fx.Graph) -> None:
    """x * 1 and x / 1 are x, bit for bit, when dtype, shape and strides stay the same."""
    for node in list(graph.nodes):
        if node.op != "call_function" or node.target not in _ONE_OPS or node.kwargs:
            continue
        source, factor = node.args
        if type(factor) not in (int, float) or factor != 1:
            continue
        before, after = _meta(source), _meta(node)
        if (isinstance(before, torch.Tensor) and isinstance(after, torch.Tensor)
                and before.dtype == after.dtype and before.shape == after.shape
                and before.stride() == after.stride()):
            node.replace_all_uses_with(source)
            graph.erase_node(node)


def _pure(target: Any) -> bool:
    if not isinstance(target, OpOverload):
        return target is operator.getitem
    return (not target._schema.is_mutable
            and torch.Tag.nondeterministic_seeded not in target.tags)


def _key(value: Any) -> Any:
    if isinstance(value, fx.Node):
        return ("node", value.name)
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(_key(v) for v in value))
    if isinstance(value, float) and math.isnan(value):
        return ("nan",)
    return (type(value).__name__, repr(value))


def _eliminate_common_subexpressions(graph: fx.Graph) -> None:
    """The same pure op on the same arguments is computed once (backward formulas repeat)."""
    seen: dict[Any, fx.Node] = {}
    for node in list(graph.nodes):
        if node.op != "call_function" or not _pure(node.target):
            continue
        key = (node.target, _key(node.args),
               tuple(sorted((name, _key(v)) for name, v in node.kwargs.items())))
        if key in seen:
            node.replace_all_uses_with(seen[key])
            graph.erase_node(node)
        else:
            seen[key] = node


def _callable(target: Any) -> Callable[..., Any]:
    """torch's own binding of an aten op where it has one (cheaper than the op overload)."""
    if isinstance(target, OpOverload):
        fn = getattr(torch, target.overloadpacket.__name__, None)
        if type(fn) is _BUILTIN:
            return fn
        return target._op
    return target


class _Emitter:
    """Straight-line Python source for an fx graph; values that are not literals are names."""

    def __init__(self, graph: fx.Graph) -> None:
        self.graph = graph
        self.namespace: dict[str, Any] = {"__builtins__": {}}
        self.names: dict[fx.Node, str] = {}

    def constant(self, value: Any) -> str:
        name = f"k{len(self.namespace)}"
        self.namespace[name] = value
        return name

    def ref(self, value: Any) -> str:
        if isinstance(value, fx.Node):
            return self.names[value]
        if isinstance(value, list):
            return "[" + ", ".join(self.ref(v) for v in value) + "]"
        if isinstance(value, tuple):
            return "(" + "".join(self.ref(v) + ", " for v in value) + ")"
        if value is None or type(value) in (bool, int, str):
            return repr(value)
        if type(value) is float and math.isfinite(value):
            return repr(value)
        return self.constant(value)

    def source(self) -> str:
        inputs: list[str] = []
        lines: list[str] = []
        for node in self.graph.nodes:
            name = f"v{len(self.names)}"
            if node.op == "placeholder":
                inputs.append(name)
            elif node.op == "get_attr":
                owner = self.graph.owning_module
                lines.append(f"    {name} = {self.constant(getattr(owner, node.target))}")
            elif node.op == "call_function":
                lines.append(f"    {name} = {self.call(node)}")
            elif node.op == "output":
                lines.append(f"    return {self.ref(list(node.args[0]))}")
            self.names[node] = name
        return f"def step({', '.join(inputs)}):\n" + "\n".join(lines) + "\n"

    def call(self, node: fx.Node) -> str:
        args, kwargs = node.args, node.kwargs
        if node.target in INFIX and len(args) == 2 and not kwargs:
            return f"{self.ref(args[0])} {INFIX[node.target]} {self.ref(args[1])}"
        if node.target is aten.neg.default and not kwargs:
            return f"-{self.ref(args[0])}"
        if node.target is operator.getitem:
            return f"{self.ref(args[0])}[{self.ref(args[1])}]"
        parts = [self.ref(a) for a in args]
        parts += [f"{key}={self.ref(value)}" for key, value in kwargs.items()]
        return f"{self.constant(_callable(node.target))}({', '.join(parts)})"


def _emit(graph: fx.Graph) -> tuple[Callable[..., Sequence[torch.Tensor]], str]:
    emitter = _Emitter(graph)
    source = emitter.source()
    namespace = emitter.namespace
    exec(compile(source, "<compiled training step>", "exec"), namespace)  # noqa: S102 - ours
    return namespace["step"], source


def _check_against_eager(step: CompiledStep, wrapper: nn.Module, params: Sequence[nn.Parameter],
                         inputs: Sequence[torch.Tensor], target: torch.Tensor) -> frozenset[int]:
    """Loss and gradients equal to eager autograd's, bit for bit; the gradless indexes."""
    saved = [p.grad for p in params]
    try:
        for p in params:
            p.grad = None
        with torch.enable_grad():
            loss = nn.functional.mse_loss(wrapper(*inputs), target)
            loss.backward()
        eager = [p.grad for p in params]
    except Exception as error:  # noqa: BLE001 - eager training will report it properly
        raise StepNotCompiled(f"the eager step failed ({_brief(error)})") from error
    finally:
        for p, grad in zip(params, saved, strict=True):
            p.grad = grad
    try:
        grads, compiled_loss = step(inputs, target)
    except Exception as error:  # noqa: BLE001
        raise StepNotCompiled(f"the compiled step failed ({_brief(error)})") from error
    if not torch.equal(compiled_loss, loss.detach()):
        raise StepNotCompiled("the compiled loss differs from eager autograd's")
    gradless = set()
    for index, (mine, theirs) in enumerate(zip(grads, eager, strict=True)):
        if theirs is None:
            if mine is not None and bool(mine.any()):
                raise StepNotCompiled("a parameter eager autograd leaves without gradient "
                                      "gets one from the compiled step")
            gradless.add(index)
        elif mine is None or not torch.equal(mine, theirs):
            raise StepNotCompiled("a compiled gradient differs from eager autograd's")
    return frozenset(gradless)
