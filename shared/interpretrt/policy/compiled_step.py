"""One behaviour-cloning step as a flat list of aten calls: recorded once, run without autograd.

Why: a structure's batch is ~300 small tensor operations (forward, MSE and backward) on tensors
of a few hundred values, and eager autograd spends more time recording and walking its graph
than computing. Recording one eager step at the dispatcher (a `TorchDispatchMode` sees every
aten call of the forward and of the backward that the autograd engine runs) gives the exact
calls eager autograd makes, in order. Autograd's bookkeeping (detaches, gradient-buffer copies),
duplicates (CSE) and multiplications by one are removed, and the rest is emitted as
straight-line Python calling torch's own bindings, run under inference mode. Same kernels on the
same inputs: the step is bit for bit the eager one, at about 0.6x its time. Recording costs one
eager step plus ~20 us per call (make_fx's fake-tensor trace of the same step took 0.2 s).

A recording is only valid for other batches if the sequence of calls does not depend on the
data. Python code can only branch on tensor values by reading them: `bool`, `float`, `.item()`
go through the dispatcher and are seen, `.tolist()` is refused while recording, `.numpy()` and
storages are refused by the validator; any of these means the step stays eager. Ops whose output
shape depends on values, and random ones, stay eager too. Then the compiled step must reproduce
eager autograd bit for bit on the recorded batch and on a second one (loss and every gradient):
that also catches what no refusal sees (a branch on `str(tensor)`). Any failure raises
`StepNotCompiled` with the reason; the trainer then trains eagerly. The emitted source is ours
(aten op names and literal arguments from the recording), never text from the structure's code.
"""

from __future__ import annotations

import contextlib
import math
import operator
import re
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import torch
from torch import fx, nn
from torch._ops import OpOverload
from torch.utils._python_dispatch import TorchDispatchMode

aten = torch.ops.aten
#: Binary aten ops emitted as Python operators (the cheapest call path into torch).
INFIX = {aten.mul.Tensor: "*", aten.add.Tensor: "+", aten.sub.Tensor: "-",
         aten.div.Tensor: "/", aten.mul.Scalar: "*", aten.div.Scalar: "/"}
_ONE_OPS = (aten.mul.Tensor, aten.mul.Scalar, aten.div.Tensor, aten.div.Scalar)
#: Calls that hand a tensor's value to Python (where an `if` could branch on it).
_READS_VALUES = frozenset({aten._local_scalar_dense.default, aten.is_nonzero.default,
                           aten.item.default})
_BUILTIN = type(torch.mul)

Example = tuple[Sequence[torch.Tensor], torch.Tensor]


# Every note `StepNotCompiled` carries, as a pattern: the parent of a sandbox child accepts a
# step note only if it is one of these (op and class names are identifiers, never free text).
_OP = r"\([A-Za-z0-9_:.]{1,80}\)"
STEP_NOTE = re.compile(
    r"it reads tensor values in Python \(an `if` on a tensor, `\.item\(\)`\)"
    r"|it reads tensor values in Python \(`\.tolist\(\)`\)"
    rf"|its output shapes depend on the data {_OP}|it draws random numbers {_OP}"
    r"|the (eager|compiled) step failed \([A-Za-z_][A-Za-z0-9_ ]{0,63}\)"
    r"|some parameters to train are not the model's own"
    r"|a gradient or the loss was not made by a recorded call"
    r"|the compiled loss differs from eager autograd's"
    r"|a parameter eager autograd leaves without gradient gets one from the compiled step"
    r"|a compiled gradient differs from eager autograd's"
)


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

    def __call__(self, inputs: Sequence[torch.Tensor], target: torch.Tensor
                 ) -> tuple[list[torch.Tensor | None], torch.Tensor]:
        with torch.inference_mode():
            out = self.run(*self.params, *self.constants, *inputs, target)
        return list(out[:-1]), out[-1]


class _Call(nn.Module):
    """Makes `model.<method>` the forward that is recorded."""

    def __init__(self, model: nn.Module, method: str) -> None:
        super().__init__()
        self.model = model
        self.method = method

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        out: torch.Tensor = getattr(self.model, self.method)(*inputs)
        return out


def compile_step(model: nn.Module, params: Sequence[nn.Parameter], examples: Sequence[Example],
                 method: str = "forward") -> CompiledStep:
    """Compile MSE(model.<method>(*inputs), target) and its gradients w.r.t. `params`.

    `examples` are one or more (inputs, target) batches of the shapes every batch will have; the
    first is recorded, and the result must match eager autograd on each. Raises
    `StepNotCompiled` with the reason.
    """
    if not examples:
        raise ValueError("compile_step needs at least one example batch")
    wrapper = _Call(model, method)
    own = {id(p) for p in wrapper.parameters()}
    if any(id(p) not in own for p in params):
        raise StepNotCompiled("some parameters to train are not the model's own")
    trained = {id(p) for p in params}
    constants = [t.detach() for t in (*wrapper.parameters(), *wrapper.buffers())
                 if id(t) not in trained]
    detached = [p.detach() for p in params]
    inputs, target = examples[0]
    graph, recorded = _record(wrapper, params, detached, constants, list(inputs), target)
    mutated = _mutated_storages(graph)
    _drop_recording_artefacts(graph, mutated)
    _drop_multiplications_by_one(graph, mutated)
    _eliminate_common_subexpressions(graph, mutated)
    graph.eliminate_dead_code()
    run, source = _emit(graph)
    ops = sum(1 for node in graph.nodes if node.op == "call_function")
    step = CompiledStep(run=run, params=detached, constants=constants, ops=ops, source=source)
    _check(step, examples[0], recorded)
    for example in examples[1:]:
        _check(step, example, _eager(wrapper, params, example))
    return step


# -- recording ----------------------------------------------------------------------------


class _Recorder(TorchDispatchMode):
    """Every aten call below autograd, with its arguments and result; flags value reads."""

    def __init__(self) -> None:
        super().__init__()  # type: ignore[no-untyped-call]  # torch leaves it unannotated
        self.calls: list[tuple[OpOverload, tuple[Any, ...], dict[str, Any], Any]] = []
        self.refusal: str | None = None

    def __torch_dispatch__(self, func: OpOverload, types: Any, args: tuple[Any, ...] = (),
                           kwargs: dict[str, Any] | None = None) -> Any:
        kwargs = kwargs or {}
        if func in _READS_VALUES:
            # Flag it before raising: structure code could catch the exception.
            self.refusal = "it reads tensor values in Python (an `if` on a tensor, `.item()`)"
            raise StepNotCompiled(self.refusal)
        if torch.Tag.dynamic_output_shape in func.tags:
            self.refusal = f"its output shapes depend on the data ({func.name()})"
        elif torch.Tag.nondeterministic_seeded in func.tags:
            self.refusal = f"it draws random numbers ({func.name()})"
        out = func(*args, **kwargs)
        self.calls.append((func, args, kwargs, out))
        return out


@contextlib.contextmanager
def _tolist_refused(recorder: _Recorder) -> Iterator[None]:
    """`.tolist()` reads values without a dispatcher call: refuse it while recording."""

    def refuse(self: torch.Tensor) -> Any:
        recorder.refusal = "it reads tensor values in Python (`.tolist()`)"
        raise StepNotCompiled(recorder.refusal)

    own = torch.Tensor.__dict__.get("tolist")  # None: inherited from TensorBase
    setattr(torch.Tensor, "tolist", refuse)  # noqa: B010 - a method swapped for the recording
    try:
        yield
    finally:
        if own is None:
            del torch.Tensor.tolist
        else:
            setattr(torch.Tensor, "tolist", own)  # noqa: B010


def _key(tensor: torch.Tensor) -> tuple[Any, ...]:
    """What identifies a tensor's value during one recording: its memory and geometry.

    Autograd saves some tensors as shallow copies (other Python objects, same memory), so object
    identity is not enough; nothing is freed while recording, so addresses are not reused.
    """
    return (tensor.untyped_storage().data_ptr(), tensor.storage_offset(), tuple(tensor.shape),
            tuple(tensor.stride()), tensor.dtype)


class _Holder(nn.Module):
    """Owns the tensor constants the recorded graph's get_attr nodes name."""


def _record(wrapper: nn.Module, params: Sequence[nn.Parameter], detached: list[torch.Tensor],
            constants: list[torch.Tensor], inputs: list[torch.Tensor], target: torch.Tensor
            ) -> tuple[fx.Graph, tuple[list[torch.Tensor | None], torch.Tensor]]:
    """The graph of one eager step, and that step's own (gradients, loss)."""
    recorder = _Recorder()
    grads, loss = _eager(wrapper, params, (inputs, target), recorder)
    if recorder.refusal:
        raise StepNotCompiled(recorder.refusal)
    builder = _GraphBuilder()
    for tensor in (*detached, *constants, *inputs, target):
        builder.placeholder(tensor)
    for func, args, kwargs, out in recorder.calls:
        builder.call(func, args, kwargs, out)
    outputs = [builder.node_of(g) if g is not None else None for g in grads]
    builder.graph.output([*outputs, builder.node_of(loss)])
    return builder.graph, (grads, loss)


class _GraphBuilder:
    """An fx graph from recorded calls; tensors from outside the step become constants."""

    def __init__(self) -> None:
        self.holder = _Holder()
        # torch types owning_module a GraphModule; fx only looks constants up on it (getattr).
        self.graph = fx.Graph(owning_module=self.holder)  # type: ignore[arg-type]  # see above
        self.values: dict[tuple[Any, ...], fx.Node] = {}
        self.keep: list[Any] = []  # every recorded value stays alive: addresses stay unique

    def _remember(self, tensor: torch.Tensor, node: fx.Node) -> None:
        node.meta["val"] = tensor
        node.meta["storage"] = tensor.untyped_storage().data_ptr()
        self.values[_key(tensor)] = node
        self.keep.append(tensor)

    def placeholder(self, tensor: torch.Tensor) -> None:
        self._remember(tensor, self.graph.placeholder(f"in{len(self.values)}"))

    def node_of(self, tensor: torch.Tensor) -> fx.Node:
        node = self.values.get(_key(tensor))
        if node is None:
            raise StepNotCompiled("a gradient or the loss was not made by a recorded call")
        return node

    def arg(self, value: Any) -> Any:
        if isinstance(value, torch.Tensor):
            node = self.values.get(_key(value))
            if node is None:  # made outside the step: a constant of the code (torch.tensor(...))
                name = f"constant{len(self.holder._buffers)}"
                self.holder.register_buffer(name, value.detach().clone())
                node = self.graph.get_attr(name)
                self._remember(value, node)
            return node
        if isinstance(value, (list, tuple)):
            return type(value)(self.arg(v) for v in value)
        return value

    def call(self, func: OpOverload, args: tuple[Any, ...], kwargs: dict[str, Any],
             out: Any) -> None:
        node = self.graph.call_function(
            func, tuple(self.arg(a) for a in args), {k: self.arg(v) for k, v in kwargs.items()})
        if isinstance(out, torch.Tensor):
            self._remember(out, node)
        elif isinstance(out, (list, tuple)):
            for index, item in enumerate(out):
                if isinstance(item, torch.Tensor):
                    self._remember(item, self.graph.call_function(operator.getitem,
                                                                  (node, index)))


def _eager(wrapper: nn.Module, params: Sequence[nn.Parameter], example: Example,
           recorder: _Recorder | None = None) -> tuple[list[torch.Tensor | None], torch.Tensor]:
    """One eager step's (gradients, loss), `.grad` left as it was; recorded with `recorder`."""
    inputs, target = example
    saved = [p.grad for p in params]
    try:
        for p in params:
            p.grad = None
        with torch.enable_grad(), contextlib.ExitStack() as watching:
            if recorder is not None:
                watching.enter_context(recorder)
                watching.enter_context(_tolist_refused(recorder))
            loss = nn.functional.mse_loss(wrapper(*inputs), target)
            loss.backward()
        return [p.grad for p in params], loss.detach()
    except Exception as error:  # noqa: BLE001 - eager training will report a real failure
        # a refusal raised inside the backward pass reaches here re-wrapped by the engine
        refusal = recorder.refusal if recorder is not None else None
        raise StepNotCompiled(refusal or f"the eager step failed ({_brief(error)})") from error
    finally:
        for p, grad in zip(params, saved, strict=True):
            p.grad = grad


def _brief(error: BaseException) -> str:
    # The class only: an error's text can hold anything structure code put there, and a step
    # note travels from the sandbox child to people (see STEP_NOTE).
    name = type(error).__name__
    return name if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name) else "an error"


# -- simplification -----------------------------------------------------------------------


def _mutated_storages(graph: fx.Graph) -> Counter[int]:
    """How often recorded calls write each memory in place (backward formulas do)."""
    mutated: Counter[int] = Counter()
    for node in graph.nodes:
        if node.op != "call_function" or not isinstance(node.target, OpOverload):
            continue
        for index, argument in enumerate(node.target._schema.arguments):
            if argument.alias_info is None or not argument.alias_info.is_write:
                continue
            value = (node.args[index] if index < len(node.args)
                     else node.kwargs.get(argument.name))
            if isinstance(value, fx.Node) and "storage" in value.meta:
                mutated[value.meta["storage"]] += 1
    return mutated


def _same_layout(a: fx.Node, b: fx.Node) -> bool:
    before, after = a.meta.get("val"), b.meta.get("val")
    return (isinstance(before, torch.Tensor) and isinstance(after, torch.Tensor)
            and before.dtype == after.dtype and before.shape == after.shape
            and before.stride() == after.stride())


def _drop_recording_artefacts(graph: fx.Graph, mutated: Counter[int]) -> None:
    """Calls eager autograd made for its own bookkeeping, not for the values.

    `detach` (saved tensors, `.grad`) is an alias; and because the recording keeps every tensor
    alive, autograd cannot hand a gradient buffer over to `.grad` and copies it
    (`new_empty_strided` + `copy_`): the copy's value is its source's.
    """
    for node in list(graph.nodes):
        if node.op != "call_function":
            continue
        if node.target is aten.detach.default:
            node.replace_all_uses_with(node.args[0])
            graph.erase_node(node)
        elif node.target is aten.copy_.default and len(node.args) == 2 and not node.kwargs:
            dest, source = node.args
            if (isinstance(dest, fx.Node) and dest.target is aten.new_empty_strided.default
                    and isinstance(source, fx.Node) and len(dest.users) == 1
                    and mutated[dest.meta.get("storage", -1)] == 1
                    and source.meta.get("storage") not in mutated
                    and _same_layout(source, node)):
                node.replace_all_uses_with(source)
                graph.erase_node(node)
                graph.erase_node(dest)


def _untouched(node: fx.Node, mutated: Counter[int]) -> bool:
    """Neither the node's result nor any tensor it reads shares memory written in place."""
    if node.meta.get("storage") in mutated:
        return False
    return all(arg.meta.get("storage") not in mutated for arg in node.all_input_nodes)


def _drop_multiplications_by_one(graph: fx.Graph, mutated: Counter[int]) -> None:
    """x * 1 and x / 1 are x, bit for bit, when dtype, shape and strides stay the same."""
    for node in list(graph.nodes):
        if node.op != "call_function" or node.target not in _ONE_OPS or node.kwargs:
            continue
        source, factor = node.args
        if type(factor) not in (int, float) or factor != 1 or not _untouched(node, mutated):
            continue
        if isinstance(source, fx.Node) and _same_layout(source, node):
            node.replace_all_uses_with(source)
            graph.erase_node(node)


def _pure(target: Any) -> bool:
    if not isinstance(target, OpOverload):
        return target is operator.getitem
    return (not target._schema.is_mutable
            and torch.Tag.nondeterministic_seeded not in target.tags)


def _cse_key(value: Any) -> Any:
    if isinstance(value, fx.Node):
        return ("node", value.name)
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(_cse_key(v) for v in value))
    if isinstance(value, float) and math.isnan(value):
        return ("nan",)
    return (type(value).__name__, repr(value))


def _eliminate_common_subexpressions(graph: fx.Graph, mutated: Counter[int]) -> None:
    """The same pure call on the same arguments is made once (backward formulas repeat)."""
    seen: dict[Any, fx.Node] = {}
    for node in list(graph.nodes):
        if node.op != "call_function" or not _pure(node.target) or not _untouched(node, mutated):
            continue
        key = (node.target, _cse_key(node.args),
               tuple(sorted((name, _cse_key(v)) for name, v in node.kwargs.items())))
        if key in seen:
            node.replace_all_uses_with(seen[key])
            graph.erase_node(node)
        else:
            seen[key] = node


# -- emission -----------------------------------------------------------------------------


def _callable(target: Any) -> Callable[..., Any]:
    """torch's own binding of an aten op where it has one (cheaper than the op overload)."""
    if isinstance(target, OpOverload):
        fn = getattr(torch, target.overloadpacket.__name__, None)
        if type(fn) is _BUILTIN:
            builtin: Callable[..., Any] = fn
            return builtin
        op: Callable[..., Any] = target._op
        return op
    function: Callable[..., Any] = target  # a Python callable the graph already names
    return function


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


# -- the check against eager autograd -----------------------------------------------------


def _check(step: CompiledStep, example: Example,
           eager: tuple[list[torch.Tensor | None], torch.Tensor]) -> None:
    """Loss and gradients equal to eager autograd's, bit for bit (None where it gives none)."""
    inputs, target = example
    try:
        grads, loss = step(inputs, target)
    except Exception as error:  # noqa: BLE001
        raise StepNotCompiled(f"the compiled step failed ({_brief(error)})") from error
    eager_grads, eager_loss = eager
    if not torch.equal(loss, eager_loss):
        raise StepNotCompiled("the compiled loss differs from eager autograd's")
    for mine, theirs in zip(grads, eager_grads, strict=True):
        if theirs is None:
            if mine is not None:
                raise StepNotCompiled("a parameter eager autograd leaves without gradient "
                                      "gets one from the compiled step")
        elif mine is None or not torch.equal(mine, theirs):
            raise StepNotCompiled("a compiled gradient differs from eager autograd's")
