"""The allow-list check that structure code must pass before it is ever run.

Structure code comes from an LLM and is treated as hostile. This module reads it as a syntax tree
only (it never imports, compiles to bytecode, or runs it) and accepts only what is listed here:

* imports of `torch`, `torch.nn`, `torch.nn.functional` and `math`; a module made of imports,
  plain constants and `nn.Module` classes whose bodies hold methods and plain constants;
* the statement and expression kinds in `_ALLOWED_SYNTAX` (no `match`, lambdas, `global`,
  generators, async code, decorators other than `staticmethod`, nested classes);
* dotted names rooted at an import (`torch.clamp`, `F.relu`, `nn.init.constant_`), resolved to
  their full path, which must be in `ALLOWED_PATHS`; a module itself (`torch.nn`, `F`) may only
  lead to such a name, never be a value;
* on any other object, only the tensor / parameter / module / return-type attributes in
  `ALLOWED_ATTRIBUTES`, and on `self` also the names the code itself defines (none of them one
  of nn.Module's own); attributes are assigned or deleted only as `self.<name>`;
* `self` only as the first parameter of a method defined directly in a class, never bound
  otherwise, and such methods reached only through `self` (so `self` is always the module);
* the built-ins in `SAFE_BUILTINS`; no binding of an imported name, a built-in or a class name;
  `with` only over torch's grad modes; `super()` only as `super().__init__(...)`.

Each refusal is one sentence naming the line ("Line 4: the code imports `os`; ..."), written for
a person or for the LLM's repair prompt; the first problem in source order is reported. This
check is a courtesy that gives that early, readable message: the boundary is the operating-system
sandbox the code runs in (`interpretrt.policy.sandbox`), which must hold even for code this
module would accept.
"""

from __future__ import annotations

import ast
import builtins
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from typing import TypeGuard

from interpretrt.policy import parsing
from interpretrt.policy.errors import CodeRejected

MAX_CODE_CHARS = 60_000
POLICY_CLASS = "RacecarPolicy"
FEATURES_CLASS = "RacecarFeatures"

# Modules the code may import with `import ...`.
ALLOWED_MODULES = frozenset({"torch", "torch.nn", "torch.nn.functional", "math"})
# Modules a dotted name may pass through on its way to an allowed name (never values themselves).
PREFIX_MODULES = ALLOWED_MODULES | {"torch.nn.init", "torch.special", "torch.linalg"}

# Built-ins the code may use; the sandbox gives it exactly these (print is a no-op there).
SAFE_BUILTINS = frozenset({
    "abs", "all", "any", "bool", "dict", "enumerate", "float", "int", "isinstance", "len",
    "list", "max", "min", "pow", "print", "range", "reversed", "round", "sorted", "sum",
    "super", "tuple", "zip", "staticmethod", "ValueError", "RuntimeError", "TypeError",
    "Exception", "True", "False", "None", "NotImplementedError", "ZeroDivisionError",
})
# Names refused with their own message: they read, write, reflect or run code.
FORBIDDEN_NAMES = frozenset({
    "open", "exec", "eval", "compile", "getattr", "setattr", "delattr", "hasattr", "globals",
    "locals", "vars", "dir", "input", "breakpoint", "exit", "quit", "help", "type", "object",
    "memoryview", "bytearray", "classmethod", "property", "id", "hash", "iter", "next",
    "callable", "issubclass", "format", "chr", "ord", "bytes", "copyright",
    "credits", "license", "BaseException", "SystemExit", "KeyboardInterrupt", "GeneratorExit",
    "os", "sys", "subprocess", "builtins", "importlib", "pickle", "socket", "shutil", "io",
})
# Names the code may not bind: Python's built-ins (shadowing them confuses the reader and this
# check alike) and the forbidden ones.
_BUILTIN_NAMES = frozenset(
    name for name in dir(builtins) if not name.startswith("_")) | SAFE_BUILTINS | FORBIDDEN_NAMES


def _words(text: str) -> frozenset[str]:
    return frozenset(text.split())


def _paths(module: str, names: str) -> frozenset[str]:
    return frozenset(f"{module}.{name}" for name in _words(names))


# Every name a dotted chain rooted at an import may reach: functions, classes, dtypes, constants.
ALLOWED_PATHS = _paths("torch", """
    abs absolute acos acosh add addmm all allclose amax amin aminmax any arange argmax argmin
    argsort as_tensor asin asinh atan atan2 atanh bmm broadcast_to bucketize cat cdist ceil chunk
    clamp clamp_max clamp_min clip clone concat concatenate cos cosh count_nonzero cross cummax
    cummin cumprod cumsum deg2rad diag diag_embed diagonal diff dist div divide dot einsum eq equal
    erf erfc exp exp2 expm1 eye flatten flip fliplr flipud float_power floor floor_divide fmax fmin
    fmod frac full full_like gather ge greater greater_equal gt heaviside hstack hypot index_select
    inner is_floating_point is_tensor isclose isfinite isinf isnan isneginf isposinf kron le lerp
    less less_equal linspace log log10 log1p log2 log_softmax logaddexp logcumsumexp logical_and
    logical_not logical_or logical_xor logit logspace logsumexp lt masked_fill matmul max maximum
    mean median meshgrid min minimum mm moveaxis mul multiply mv nan_to_num nanmean nanmedian
    nansum narrow ne neg negative nonzero norm numel ones ones_like outer permute pow prod
    rad2deg rand rand_like randn randn_like reciprocal relu remainder repeat_interleave reshape
    roll rot90 round rsqrt searchsorted select sgn sigmoid sign signbit sin sinc sinh softmax sort
    split sqrt square squeeze stack std sub subtract sum swapaxes t take_along_dim tan tanh tensor
    tensordot tile topk trace transpose trapezoid tril triu true_divide trunc unbind unflatten
    unsqueeze var vstack where xlogy zeros zeros_like
    no_grad enable_grad inference_mode manual_seed
    float32 float64 float16 bfloat16 float double half int8 int16 int32 int64 uint8 short int long
    bool
    Tensor Size finfo iinfo FloatTensor DoubleTensor LongTensor BoolTensor
    pi e inf nan
""") | _paths("torch.special", "expit erf erfc logit xlogy") | _paths(
    "torch.linalg", "norm vector_norm matrix_norm") | _paths("torch.nn", """
    Module Parameter Buffer ParameterList ParameterDict ModuleList ModuleDict Sequential Linear
    Bilinear Identity Flatten Unflatten ReLU ReLU6 LeakyReLU PReLU ELU SELU CELU GELU SiLU Mish
    Tanh Sigmoid Hardtanh Hardsigmoid Hardswish Softplus Softsign Softmax LogSoftmax LogSigmoid
    Tanhshrink Dropout LayerNorm BatchNorm1d Conv1d Embedding GRU GRUCell LSTM LSTMCell RNN RNNCell
""") | _paths("torch.nn.functional", """
    relu relu6 leaky_relu elu selu celu gelu silu mish softplus softsign sigmoid tanh hardtanh
    hardsigmoid hardswish logsigmoid tanhshrink softshrink hardshrink threshold softmax softmin
    log_softmax normalize linear bilinear dropout pad layer_norm one_hot cosine_similarity
    pairwise_distance glu prelu
""") | _paths("torch.nn.init", """
    constant_ zeros_ ones_ eye_ normal_ uniform_ trunc_normal_ xavier_uniform_ xavier_normal_
    kaiming_uniform_ kaiming_normal_ orthogonal_ calculate_gain
""") | _paths("math", """
    pi e tau inf nan sqrt cbrt exp exp2 expm1 log log2 log10 log1p pow sin cos tan asin acos atan
    atan2 sinh cosh tanh asinh acosh atanh hypot degrees radians floor ceil trunc fabs copysign
    fmod remainder isfinite isinf isnan isclose erf erfc gamma lgamma prod fsum dist factorial
    comb perm gcd lcm isqrt modf frexp ldexp
""")

# Attributes any other object may have read: tensor methods, in-place ones (for initialising
# under `torch.no_grad()`), tensor properties and torch.max's values / indices, nn.Module and
# layer attributes, and those of lists, dicts, torch.Size, dtypes and finfo. None of them reaches
# a module, files or processes (tests/policy/test_validation_allowlist.py checks); `cpu` and
# `modules` are left out because `torch.cpu` and `torch.nn.modules` are modules.
ALLOWED_ATTRIBUTES = _words("""
    abs absolute acos acosh add addmm all amax amin aminmax any argmax argmin argsort asin asinh
    atan atan2 atanh bmm bool ceil chunk clamp clamp_max clamp_min clip clone contiguous cos cosh
    count_nonzero cross cummax cummin cumprod cumsum deg2rad detach diag diag_embed diagonal diff
    dim dist div divide dot double eq erf erfc exp exp2 expand expand_as expm1 flatten flip fliplr
    flipud float floor floor_divide fmax fmin fmod frac gather ge greater gt half hypot
    index_select int isclose isfinite isinf isnan item le lerp less log log10 log1p log2
    log_softmax logaddexp logical_and logical_not logical_or logical_xor logit logsumexp long lt
    masked_fill matmul max maximum mean median min minimum mm moveaxis mul multiply mv nan_to_num
    nanmean nansum narrow ne neg negative new_full new_ones new_tensor new_zeros nonzero norm
    numel outer permute pow prod rad2deg reciprocal relu remainder repeat repeat_interleave
    reshape reshape_as roll round rsqrt sgn sigmoid sign sin sinc sinh size softmax sort split
    sqrt square squeeze std sub subtract sum swapaxes t tan tanh tile to tolist topk transpose
    tril triu true_divide trunc type_as unbind unflatten unsqueeze var view view_as where xlogy
""") | _words("""
    abs_ add_ clamp_ clamp_max_ clamp_min_ copy_ div_ exp_ fill_ masked_fill_ mul_ neg_ normal_
    pow_ requires_grad_ sqrt_ sub_ uniform_ zero_
""") | _words("""
    T mT shape dtype device data requires_grad is_leaf ndim real imag values indices
""") | _words("""
    weight bias in_features out_features parameters named_parameters buffers named_buffers
    children named_children named_modules register_buffer register_parameter add_module training
    train eval zero_grad
""") | _words("""
    append extend insert pop index count keys items get copy update
    is_floating_point is_complex is_signed itemsize eps tiny resolution bits conjugate is_integer
""")

# What nn.Module itself defines: the code may read the ones in ALLOWED_ATTRIBUTES on `self` but
# may not define any of them (a parameter named `float` or a method named `apply` would replace
# torch's own), except the methods a module is meant to override.
_MODULE_OWN = _words("""
    T_destination _apply _backward_hooks _backward_pre_hooks _buffers _call_impl
    _compiled_call_impl _forward_hooks _forward_hooks_always_called _forward_hooks_with_kwargs
    _forward_pre_hooks _forward_pre_hooks_with_kwargs _get_backward_hooks
    _get_backward_pre_hooks _get_name _is_full_backward_hook _load_from_state_dict
    _load_state_dict_post_hooks _load_state_dict_pre_hooks _maybe_warn_non_full_backward_hook
    _modules _named_members _non_persistent_buffers_set _parameters
    _register_load_state_dict_pre_hook _register_state_dict_hook _replicate_for_data_parallel
    _save_to_state_dict _slow_forward _state_dict_hooks _state_dict_pre_hooks _version
    _wrapped_call_impl add_module apply bfloat16 buffers call_super_init children compile cpu
    cuda double dump_patches eval extra_repr float forward get_buffer get_extra_state
    get_parameter get_submodule half ipu load_state_dict modules mtia named_buffers
    named_children named_modules named_parameters parameters register_backward_hook
    register_buffer register_forward_hook register_forward_pre_hook register_full_backward_hook
    register_full_backward_pre_hook register_load_state_dict_post_hook
    register_load_state_dict_pre_hook register_module register_parameter
    register_state_dict_post_hook register_state_dict_pre_hook requires_grad_ set_extra_state
    set_submodule share_memory state_dict to to_empty train training type xpu zero_grad
""")
_OVERRIDABLE = frozenset({"forward", "extra_repr"})
# `self.<method>("name", value)` calls that define `self.name`.
_REGISTERING = frozenset({"register_buffer", "register_parameter", "add_module",
                          "register_module"})
_GRAD_CONTEXTS = frozenset({"torch.no_grad", "torch.enable_grad", "torch.inference_mode"})
_ALLOWED_DECORATORS = frozenset({"staticmethod"})

# Syntax refused with its own message (the node is not looked into further).
_REFUSED_SYNTAX: dict[type[ast.AST], str] = {
    ast.Lambda: "lambdas are not allowed; write the operation out or add a method.",
    ast.Global: "`global` and `nonlocal` are not allowed; keep state on `self`.",
    ast.Nonlocal: "`global` and `nonlocal` are not allowed; keep state on `self`.",
    ast.AsyncFunctionDef: "asynchronous code is not allowed in a policy.",
    ast.AsyncFor: "asynchronous code is not allowed in a policy.",
    ast.AsyncWith: "asynchronous code is not allowed in a policy.",
    ast.Await: "asynchronous code is not allowed in a policy.",
    ast.Yield: "generators (`yield`) are not allowed in a policy.",
    ast.YieldFrom: "generators (`yield`) are not allowed in a policy.",
    ast.Match: "`match` statements are not allowed in a policy; use `if` / `elif` instead.",
    ast.TryStar: "`except*` is not allowed in a policy; use a plain `try` / `except`.",
    ast.Import: "imports must be at the top of the module, not inside the class.",
    ast.ImportFrom: "imports must be at the top of the module, not inside the class.",
}
# Every other kind of node the code may contain (operators and contexts are allowed by kind).
_ALLOWED_SYNTAX: frozenset[type[ast.AST]] = frozenset({
    ast.Module, ast.ClassDef, ast.FunctionDef, ast.arguments, ast.arg, ast.keyword,
    ast.Return, ast.Delete, ast.Assign, ast.AugAssign, ast.AnnAssign, ast.For, ast.While, ast.If,
    ast.With, ast.withitem, ast.Raise, ast.Try, ast.ExceptHandler, ast.Assert, ast.Expr,
    ast.Pass, ast.Break, ast.Continue,
    ast.BoolOp, ast.NamedExpr, ast.BinOp, ast.UnaryOp, ast.IfExp, ast.Dict, ast.Set, ast.ListComp,
    ast.SetComp, ast.DictComp, ast.GeneratorExp, ast.comprehension, ast.Compare, ast.Call,
    ast.FormattedValue, ast.JoinedStr, ast.Constant, ast.Attribute, ast.Subscript, ast.Starred,
    ast.Name, ast.List, ast.Tuple, ast.Slice,
})
_OPERATOR_KINDS = (ast.operator, ast.unaryop, ast.cmpop, ast.boolop, ast.expr_context)

_USE_TENSOR_OPS = "use plain tensor operations such as torch.clamp or F.relu"


def _reject(message: str, node: ast.AST | None = None) -> CodeRejected:
    line = getattr(node, "lineno", None) if node is not None else None
    text = f"Line {line}: {message}" if line else message
    return CodeRejected(text, line=line)


def validate_code(code: str, class_name: str = POLICY_CLASS) -> None:
    """Raise `CodeRejected` (one sentence with the line) unless the code passes the allow-list.

    `class_name` is `RacecarPolicy` for a structured policy, `RacecarFeatures` for the feature
    layer of the feature-MLP variant; either must subclass `nn.Module` and define `forward` with
    `self` and two inputs (tiles, indicators). The first problem in source order is reported.
    """
    tree = _parse(code)
    checker = _Checker(tree)
    try:
        checker.run()
    except RecursionError:
        raise _reject("the code is too deeply nested to read; simplify its expressions.") from None
    problem = _class_problem(tree, checker.aliases, class_name)
    if problem is not None:
        node, message, last = problem
        checker.report(node, message, last)
    checker.raise_first()


def _parse(code: str) -> ast.Module:
    if not isinstance(code, str) or not code.strip():
        raise _reject("the code is empty; send a module that defines the policy class.")
    if len(code) > MAX_CODE_CHARS:
        raise _reject(
            f"the code is {len(code)} characters long; a structure must stay under "
            f"{MAX_CODE_CHARS} characters."
        )
    if "\x00" in code:
        raise _reject("the code contains a NUL character; send plain text.")
    try:
        return parsing.parse(code)
    except SyntaxError as exc:
        raise CodeRejected(
            f"Line {exc.lineno}: the code is not valid Python ({exc.msg}).", line=exc.lineno
        ) from None
    except (RecursionError, MemoryError, ValueError):
        raise _reject("the code is too deeply nested to read; simplify its expressions.") from None


# --- what the code defines ----------------------------------------------------------------------


def _str_value(node: ast.AST | None) -> str | None:
    """The text of a string constant; None for any other node."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    return None


def _is_str_constant(node: ast.AST | None) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, str)


def _is_self(node: ast.AST) -> bool:
    return isinstance(node, ast.Name) and node.id == "self"


def _registered_name(node: ast.Call) -> ast.expr | None:
    """The name argument of `self.register_buffer(name, ...)` and its kin, else None."""
    func = node.func
    if isinstance(func, ast.Attribute) and _is_self(func.value) and func.attr in _REGISTERING:
        return node.args[0] if node.args else next(
            (k.value for k in node.keywords if k.arg == "name"), None)
    return None


def _names_on_class(tree: ast.Module, methods: bool) -> set[str]:
    """The class constants and static methods of the code's classes (and, if `methods`, every
    method): what `RacecarPolicy.<name>` (or `self.<name>`) may read."""
    names: set[str] = set()
    for node in tree.body:
        for statement in node.body if isinstance(node, ast.ClassDef) else []:
            if isinstance(statement, ast.FunctionDef) and (methods or any(
                    isinstance(d, ast.Name) and d.id == "staticmethod"
                    for d in statement.decorator_list)):
                names.add(statement.name)
            elif isinstance(statement, ast.Assign | ast.AnnAssign):
                names.update(_target_names(statement))
    return names


def _names_on_self(tree: ast.Module) -> set[str]:
    """Names the code defines for `self.<name>`: methods, class constants, attributes it sets."""
    names = _names_on_class(tree, methods=True)
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and _is_self(node.value) and isinstance(
                node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Call):
            name = _str_value(_registered_name(node))
            if name is not None:
                names.add(name)
    return names


def _target_names(node: ast.Assign | ast.AnnAssign) -> list[str]:
    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
    return [target.id for target in targets if isinstance(target, ast.Name)]


def _bound_names(tree: ast.Module) -> set[str]:
    """Every name the code itself binds: assignments, parameters, definitions, loop targets."""
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store | ast.Del):
            bound.add(node.id)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.FunctionDef | ast.ClassDef | ast.ExceptHandler) and node.name:
            bound.add(node.name)
    return bound


def _dotted(node: ast.expr) -> list[str] | None:
    """`a.b.c` as ["a", "b", "c"], or None when the chain does not start at a plain name."""
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return parts[::-1]


# --- imports and the top level --------------------------------------------------------------


def _bad_import(name: str) -> str:
    return (f"the code imports `{name}`; only `torch`, `torch.nn`, `torch.nn.functional` and "
            "`math` may be imported.")


def _import_targets(node: ast.Import | ast.ImportFrom) -> Iterator[tuple[str, str] | str]:
    """(bound name, full path) for each name the import binds, or a refusal message."""
    if isinstance(node, ast.Import):
        for alias in node.names:
            if alias.name not in ALLOWED_MODULES:
                yield _bad_import(alias.name)
            elif alias.asname:
                yield alias.asname, alias.name
            else:
                root = alias.name.split(".")[0]
                yield root, root
        return
    module = node.module or ""
    if node.level:
        yield _bad_import("." * node.level + module)
        return
    if module == "__future__" and all(a.name == "annotations" for a in node.names):
        return
    if module not in ALLOWED_MODULES:
        yield _bad_import(module)
        return
    for alias in node.names:
        yield _from_import(module, alias)


def _from_import(module: str, alias: ast.alias) -> tuple[str, str] | str:
    if alias.name == "*":
        return f"`from {module} import *` is not allowed; import names one by one."
    path = f"{module}.{alias.name}"
    if path not in ALLOWED_PATHS and path not in PREFIX_MODULES:
        return (f"the code imports `{alias.name}` from `{module}`, which is not allowed; use "
                "`import torch`, `from torch import nn` or `import torch.nn.functional as F`.")
    return alias.asname or alias.name, path


def _is_plain_constant(node: ast.AST) -> bool:
    """Literals and arithmetic on them (`2 * math.pi` included), tuples, lists, dicts of them."""
    if isinstance(node, ast.Constant):
        return True
    if isinstance(node, ast.UnaryOp):
        return _is_plain_constant(node.operand)
    if isinstance(node, ast.BinOp):
        return _is_plain_constant(node.left) and _is_plain_constant(node.right)
    if isinstance(node, ast.Tuple | ast.List):
        return all(_is_plain_constant(item) for item in node.elts)
    if isinstance(node, ast.Dict):
        return all(key is not None and _is_plain_constant(key) for key in node.keys) and all(
            _is_plain_constant(value) for value in node.values)
    if isinstance(node, ast.Name):
        return True  # another constant; names are checked on their own
    return isinstance(node, ast.Attribute) and _dotted(node) is not None  # `math.pi`, checked


def _constant_problem(node: ast.Assign | ast.AnnAssign) -> str | None:
    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
    if not all(isinstance(target, ast.Name) for target in targets):
        return "only plain names may be assigned outside the methods."
    if node.value is None or not _is_plain_constant(node.value):
        return ("only plain constants (numbers, strings, tuples of them) may be assigned outside "
                "the methods; build tensors and parameters inside `__init__`.")
    return None


# --- the checker ----------------------------------------------------------------------------


class _Checker(ast.NodeVisitor):
    """Walks the tree once and records every problem; the first in source order is reported."""

    def __init__(self, tree: ast.Module) -> None:
        self.tree = tree
        # (where, line, message): by start, then end, so that `a.b.c` reports `a.b` first
        self.problems: list[tuple[tuple[float, ...], int | None, str]] = []
        self.aliases: dict[str, str] = {}
        self.classes = {node.name for node in tree.body if isinstance(node, ast.ClassDef)}
        self.on_self = _names_on_self(tree)
        # A normal method is reached only through `self`, so that its `self` is the module.
        self.on_class = _names_on_class(tree, methods=False)
        self.bound = _bound_names(tree)
        self.in_method = False  # inside a normal method (or a function nested in one)

    def report(self, node: ast.AST | None, message: str, last: bool = False) -> None:
        """Record a problem at `node`; `last` ones (a missing class) sort after all others."""
        fields = ("lineno", "col_offset", "end_lineno", "end_col_offset")
        where = tuple(float(getattr(node, name, 0) or 0) for name in fields)
        line = getattr(node, "lineno", None)
        self.problems.append(((float(last), *where), line, message))

    def raise_first(self) -> None:
        if self.problems:
            _, line, message = min(self.problems)
            raise CodeRejected(f"Line {line}: {message}" if line else message, line=line)

    def run(self) -> None:
        self._collect_imports()
        self.visit(self.tree)

    @contextmanager
    def _scope(self, in_method: bool) -> Iterator[None]:
        saved = self.in_method
        self.in_method = in_method
        try:
            yield
        finally:
            self.in_method = saved

    def visit(self, node: ast.AST) -> None:
        refused = _REFUSED_SYNTAX.get(type(node))
        if refused is not None:
            self.report(node, refused)
        elif type(node) in _ALLOWED_SYNTAX:
            super().visit(node)
        elif not isinstance(node, _OPERATOR_KINDS):
            self.report(node, f"`{type(node).__name__}` syntax is not allowed in a policy; "
                              "keep to plain assignments, arithmetic, calls and `if` / `for`.")

    # --- the module and its classes --------------------------------------------------------

    def _collect_imports(self) -> None:
        for node in self.tree.body:
            if not isinstance(node, ast.Import | ast.ImportFrom):
                continue
            for target in _import_targets(node):
                if isinstance(target, str):
                    self.report(node, target)
                else:
                    self._bind_import(node, *target)

    def _bind_import(self, node: ast.AST, name: str, path: str) -> None:
        if name == "self" or name.startswith("__") or name in _BUILTIN_NAMES:
            self.report(node, f"`{name}` may not be the name of an import; import under a name "
                              "such as `torch`, `nn`, `F` or `math`.")
        elif self.aliases.get(name, path) != path:
            self.report(node, f"`{name}` is already imported as `{self.aliases[name]}`; import "
                              "each module under one name.")
        else:
            self.aliases[name] = path

    def visit_Module(self, node: ast.Module) -> None:
        for statement in node.body:
            if isinstance(statement, ast.Import | ast.ImportFrom):
                continue
            if isinstance(statement, ast.ClassDef):
                self._visit_class(statement)
            elif isinstance(statement, ast.Assign | ast.AnnAssign):
                self._visit_constant(statement)
            elif isinstance(statement, ast.Expr) and _is_str_constant(statement.value):
                continue  # the module docstring, or an inert string
            elif isinstance(statement, ast.FunctionDef):
                self.report(statement, f"the function `{statement.name}` is defined outside the "
                                       "class; make it a method of the policy class instead.")
            else:
                self.report(statement, "the module runs code at the top level; only imports, "
                                       "plain constants and the class definition may appear "
                                       "outside the class.")

    def _visit_constant(self, node: ast.Assign | ast.AnnAssign) -> None:
        problem = _constant_problem(node)
        if problem is not None:
            self.report(node, problem)
        else:
            self.generic_visit(node)

    def _visit_class(self, node: ast.ClassDef) -> None:
        self._check_definition_name(node.name, node)
        if getattr(node, "type_params", None):
            self.report(node, f"the class `{node.name}` may not declare type parameters.")
        if node.decorator_list:
            self.report(node.decorator_list[0], f"the class `{node.name}` may not have a "
                                                "decorator.")
        if node.keywords:
            self.report(node, f"the class `{node.name}` may not pass keywords such as a "
                              "metaclass.")
        for base in node.bases:
            self.visit(base)
        for statement in node.body:
            self._visit_class_statement(node, statement)

    def _visit_class_statement(self, owner: ast.ClassDef, statement: ast.stmt) -> None:
        if isinstance(statement, ast.FunctionDef):
            self._visit_method(statement)
        elif isinstance(statement, ast.Assign | ast.AnnAssign):
            for name in _target_names(statement):
                self._check_self_definition(name, statement)
            self._visit_constant(statement)
        elif isinstance(statement, ast.AsyncFunctionDef):
            self.visit(statement)
        elif not (isinstance(statement, ast.Pass)
                  or isinstance(statement, ast.Expr) and _is_str_constant(statement.value)):
            self.report(statement, f"the body of class `{owner.name}` may hold only methods and "
                                   "plain constants.")

    def visit_ClassDef(self, node: ast.ClassDef) -> None:
        self.report(node, f"the class `{node.name}` is defined inside another definition; define "
                          "every class at the top level of the module.")

    def _check_definition_name(self, name: str, node: ast.AST) -> None:
        if name.startswith("__") and name != "__init__":
            self.report(node, f"the name `{name}` is not allowed; only `__init__` may be defined "
                              "with double underscores.")
        elif name != "__init__":
            self._check_binding(name, node)

    # --- functions -------------------------------------------------------------------------

    def _visit_method(self, node: ast.FunctionDef) -> None:
        if node.name.startswith("__") and node.name != "__init__":
            self._check_definition_name(node.name, node)
        elif node.name in self.aliases:
            self.report(node, f"the method `{node.name}` has the name of an import; give it "
                              "another name.")
        else:
            self._check_self_definition(node.name, node)
        static = self._method_decorators(node)
        if not static and node.name in ALLOWED_ATTRIBUTES:
            # `RacecarPolicy.values(tiles)` would then run the method with a tensor as `self`.
            self.report(node, f"the method `{node.name}` has the name of a tensor attribute; "
                              f"give it another name such as `compute_{node.name}`.")
        positional = [*node.args.posonlyargs, *node.args.args]
        self_arg = None if static or not positional else positional[0]
        if not static and (self_arg is None or self_arg.arg != "self"):
            self.report(node, f"the first parameter of the method `{node.name}` must be `self` "
                              "(or mark the method `@staticmethod`).")
        self._visit_function(node, self_arg, in_method=not static)

    def _method_decorators(self, node: ast.FunctionDef) -> bool:
        """Report decorators other than `@staticmethod`; True when the method is static."""
        static = False
        for decorator in node.decorator_list:
            if isinstance(decorator, ast.Name) and decorator.id in _ALLOWED_DECORATORS:
                static = True
            else:
                self.report(decorator, f"the decorator on `{node.name}` is not allowed; only "
                                       "`@staticmethod` is.")
        return static

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        """A function nested in a method: a closure, with no decorator and no `self` of its own."""
        self._check_definition_name(node.name, node)
        for decorator in node.decorator_list:
            self.report(decorator, f"the decorator on `{node.name}` is not allowed.")
        self._visit_function(node, None, in_method=self.in_method)

    def _visit_function(self, node: ast.FunctionDef, self_arg: ast.arg | None,
                        in_method: bool) -> None:
        if getattr(node, "type_params", None):
            self.report(node, f"`{node.name}` may not declare type parameters.")
        args = node.args
        for default in (*args.defaults, *args.kw_defaults):
            if default is not None:
                self.visit(default)
        every_arg = [*args.posonlyargs, *args.args, *args.kwonlyargs]
        every_arg += [a for a in (args.vararg, args.kwarg) if a is not None]
        for arg in every_arg:
            if arg is not self_arg:
                self._check_binding(arg.arg, arg)
            if arg.annotation is not None:
                self.visit(arg.annotation)
        if node.returns is not None:
            self.visit(node.returns)
        with self._scope(in_method):
            for statement in node.body:
                self.visit(statement)

    # --- names -----------------------------------------------------------------------------

    def _check_binding(self, name: str, node: ast.AST) -> None:
        """A name the code binds: never `self`, an import, a built-in, a class or a dunder."""
        if name == "self":
            self.report(node, "`self` may only be the first parameter of a method and is never "
                              "assigned; give this variable another name.")
        elif name.startswith("__"):
            self.report(node, f"the name `{name}` is not allowed; double-underscore names reach "
                              "Python's internals.")
        elif name in self.aliases:
            self.report(node, f"`{name}` is an imported name and may not be reassigned; give "
                              "this variable another name.")
        elif name in _BUILTIN_NAMES:
            kind = "a Python built-in" if hasattr(builtins, name) else "a forbidden module"
            self.report(node, f"`{name}` is the name of {kind}; give this variable another "
                              "name.")

    def visit_Name(self, node: ast.Name) -> None:
        if not isinstance(node.ctx, ast.Load):
            self._check_binding(node.id, node)
            if node.id in self.classes:
                self.report(node, f"`{node.id}` is a class of the code and may not be "
                                  "reassigned; give this variable another name.")
        else:
            self._check_load(node.id, node)

    def _check_load(self, name: str, node: ast.AST) -> None:
        if name == "self":
            if not self.in_method:
                self.report(node, "`self` is only defined inside a method of the class (not in "
                                  "a static method, a default value or the class body).")
        elif name in self.aliases:
            if self.aliases[name] in PREFIX_MODULES:
                self.report(node, _module_value(name, self.aliases[name]))
        elif name == "super":
            self.report(node, "`super()` may only be used as `super().__init__()`.")
        elif name.startswith("__"):
            self.report(node, f"the name `{name}` is not allowed; double-underscore names reach "
                              "Python's internals.")
        elif name in FORBIDDEN_NAMES:
            self.report(node, f"`{name}` is not allowed in a policy; a policy may only compute "
                              "with tensors.")
        elif name not in self.bound and name not in SAFE_BUILTINS:
            self.report(node, f"the name `{name}` is neither defined in the code nor an allowed "
                              "built-in; define it, or use torch / math instead.")

    def visit_ExceptHandler(self, node: ast.ExceptHandler) -> None:
        if node.name:
            self._check_binding(node.name, node)
        self.generic_visit(node)

    def visit_comprehension(self, node: ast.comprehension) -> None:
        if node.is_async:
            self.report(node.target, "asynchronous code is not allowed in a policy.")
        self.generic_visit(node)

    def visit_keyword(self, node: ast.keyword) -> None:
        if node.arg is not None and node.arg.startswith("__"):
            self.report(node, f"the keyword `{node.arg}` is not allowed.")
        self.generic_visit(node)

    # --- attributes ------------------------------------------------------------------------

    def visit_Attribute(self, node: ast.Attribute) -> None:
        if not isinstance(node.ctx, ast.Load):
            self._check_attribute_store(node)
            return
        if node.attr == "__init__" and self._is_super_call(node.value):
            for arg in node.value.args:
                self.visit(arg)  # super(RacecarPolicy, self): not the name `super` itself
            return
        path = self._resolve(node)
        if node.attr.startswith("__"):
            self.report(node, _dunder_attribute(node.attr))
            if path is None:
                self.visit(node.value)
        elif path is not None:
            self._check_path(node, path)
        elif _is_self(node.value):
            self._check_self_attribute(node)
            self.visit(node.value)
        else:
            self._check_attribute(node)
            self.visit(node.value)

    def _resolve(self, node: ast.expr) -> str | None:
        """The full path of a name or dotted chain rooted at an import, else None."""
        parts = _dotted(node)
        if parts is None or parts[0] not in self.aliases:
            return None
        return ".".join([self.aliases[parts[0]], *parts[1:]])

    def _check_path(self, node: ast.Attribute, path: str) -> None:
        if path in ALLOWED_PATHS:
            return
        written = _dotted(node) or []
        if path in PREFIX_MODULES:
            self.report(node, _module_value(".".join(written), path))
            return
        resolved = path.split(".")
        known = max((n for n in range(1, len(resolved))
                     if ".".join(resolved[:n]) in PREFIX_MODULES | ALLOWED_PATHS), default=1)
        shown = ".".join(written[:len(written) - (len(resolved) - known) + 1])
        library = "math" if resolved[0] == "math" else "torch"
        self.report(node, f"`{shown}` is not one of the {library} names a policy may use; "
                          f"{_USE_TENSOR_OPS}.")

    def _check_self_attribute(self, node: ast.Attribute) -> None:
        name = node.attr
        if name.startswith("__"):
            self.report(node, _dunder_attribute(name))
        elif name not in ALLOWED_ATTRIBUTES and name not in self.on_self:
            if name in _MODULE_OWN:
                self.report(node, f"`self.{name}` is part of nn.Module's machinery, which a "
                                  "policy may not use; compute with its parameters instead.")
            else:
                self.report(node, f"`self.{name}` is never defined in the code; assign it in "
                                  f"`__init__` (for example `self.{name} = nn.Parameter(...)`).")

    def _check_attribute(self, node: ast.Attribute) -> None:
        name = node.attr
        if name.startswith("__"):
            self.report(node, _dunder_attribute(name))
        elif name.startswith("_"):
            self.report(node, f"the attribute `{name}` is not allowed; names starting with `_` "
                              "are private to torch.")
        elif name in ALLOWED_ATTRIBUTES:
            return
        elif isinstance(node.value, ast.Name) and node.value.id in self.classes and (
                name in self.on_class):
            return  # `RacecarPolicy.SCALE`, `RacecarPolicy.helper`: a constant, a static method
        elif name in ("format", "format_map"):
            self.report(node, f"the string method `{name}` is not allowed; use an f-string.")
        elif name in self.on_self:
            self.report(node, f"the attribute `{name}` is the code's own name and may only be "
                              f"read as `self.{name}`, on the module that defines it.")
        else:
            self.report(node, f"the attribute `{name}` is not one of the tensor and module "
                              f"attributes a policy may use; {_USE_TENSOR_OPS}.")

    def _check_attribute_store(self, node: ast.Attribute) -> None:
        if not _is_self(node.value):
            self.report(node, "attributes may only be assigned or deleted as `self.<name>`; to "
                              "change a tensor in place use `with torch.no_grad():` and a method "
                              "such as `.fill_()` or `.copy_()`.")
            return
        self._check_self_definition(node.attr, node)
        self.visit(node.value)

    def _check_self_definition(self, name: str, node: ast.AST) -> None:
        """A name the code defines for `self`: no dunder, none of nn.Module's own names."""
        if name.startswith("__") and name != "__init__":
            self.report(node, _dunder_attribute(name))
        elif name in _MODULE_OWN and name not in _OVERRIDABLE:
            self.report(node, f"`{name}` is one of nn.Module's own names; give it another name "
                              f"such as `{name.strip('_')}_value`.")

    # --- calls and `with` ------------------------------------------------------------------

    def _is_super_call(self, node: ast.expr) -> TypeGuard[ast.Call]:
        """`super()` or `super(<a class of the code>, self)`."""
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id == "super" and not node.keywords):
            return False
        if not node.args:
            return True
        return (len(node.args) == 2 and isinstance(node.args[0], ast.Name)
                and node.args[0].id in self.classes and _is_self(node.args[1]))

    def visit_Call(self, node: ast.Call) -> None:
        name = _registered_name(node)
        func = node.func
        if isinstance(func, ast.Attribute) and _is_self(func.value) and func.attr in _REGISTERING:
            text = _str_value(name)
            if text is None or not text.isidentifier():
                self.report(node, f"the name given to `self.{func.attr}` must be a plain string "
                                  "such as \"scale\".")
            else:
                self._check_self_definition(text, node)
        self.generic_visit(node)

    def visit_With(self, node: ast.With) -> None:
        for item in node.items:
            expr = item.context_expr
            path = self._resolve(expr.func) if isinstance(expr, ast.Call) else None
            if path not in _GRAD_CONTEXTS:
                self.report(node, "`with` may only be used as `with torch.no_grad():` (or "
                                  "`torch.enable_grad()`, `torch.inference_mode()`).")
        self.generic_visit(node)


_MODULE_EXAMPLES = {"torch": "clamp", "torch.nn": "Linear", "torch.nn.functional": "relu",
                    "torch.nn.init": "constant_", "torch.special": "expit",
                    "torch.linalg": "norm", "math": "pi"}


def _module_value(written: str, path: str) -> str:
    return (f"`{written}` is a module, which a policy may use only to reach one of its names "
            f"such as `{written}.{_MODULE_EXAMPLES[path]}`, never as a value (assigned, passed, "
            "returned or indexed).")


def _dunder_attribute(name: str) -> str:
    if name == "__init__":
        return "`__init__` may only be reached as `super().__init__()`."
    return (f"the attribute `{name}` is not allowed; double-underscore attributes reach Python's "
            "internals.")


# --- the policy class -----------------------------------------------------------------------


def _is_module_base(base: ast.expr, aliases: dict[str, str]) -> bool:
    """True for `nn.Module`, `torch.nn.Module` or `Module` imported from torch.nn."""
    parts = _dotted(base)
    if parts is None or parts[0] not in aliases:
        return False
    return ".".join([aliases[parts[0]], *parts[1:]]) == "torch.nn.Module"


def _class_problem(tree: ast.Module, aliases: dict[str, str],
                   class_name: str) -> tuple[ast.AST | None, str, bool] | None:
    """Where and why the classes are not an `nn.Module` named `class_name` with its forward."""
    classes = {node.name: node for node in tree.body if isinstance(node, ast.ClassDef)}
    for node in classes.values():
        if not node.bases or not all(
            _is_module_base(base, aliases) or (isinstance(base, ast.Name) and base.id in classes)
            for base in node.bases
        ):
            return node, f"the class `{node.name}` must subclass `nn.Module`.", True
    target = classes.get(class_name)
    if target is None:
        found = ", ".join(f"`{name}`" for name in classes) or "none"
        return None, (f"the code must define a class named `{class_name}(nn.Module)` (classes "
                      f"found: {found})."), True
    methods = {stmt.name: stmt for stmt in target.body if isinstance(stmt, ast.FunctionDef)}
    forward = methods.get("forward")
    if forward is None:
        return target, (f"the class `{class_name}` has no `forward(self, tiles, indicators)` "
                        "method."), True
    args = forward.args
    positional = [a.arg for a in (*args.posonlyargs, *args.args)]
    if args.vararg or args.kwarg or args.kwonlyargs or len(positional) != 3:
        return forward, (f"`forward` must take exactly `(self, tiles, indicators)`, not "
                         f"`({', '.join(_signature_names(args))})`."), False
    if positional[0] != "self" or forward.decorator_list:
        return forward, "`forward` must be a plain method whose first argument is `self`.", False
    return None


def _signature_names(args: ast.arguments) -> Iterable[str]:
    yield from (a.arg for a in (*args.posonlyargs, *args.args))
    if args.vararg:
        yield "*" + args.vararg.arg
    yield from (a.arg for a in args.kwonlyargs)
    if args.kwarg:
        yield "**" + args.kwarg.arg
