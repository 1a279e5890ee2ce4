"""The allow-list check that structure code must pass before it is ever run.

Structure code comes from an LLM and is treated as hostile. This module reads it as a syntax tree
only (it never imports, compiles to bytecode, or runs it) and refuses anything outside a small
allow-list: imports of torch / torch.nn / torch.nn.functional / math, a module made of imports,
plain constants and classes, no dunder access, no reflection or I/O built-ins, no torch entry
points into files, processes or native code. The sandbox is the second wall; this one gives a
person a sentence they can act on ("Line 4 imports `os`; ...").
"""

from __future__ import annotations

import ast
from collections.abc import Iterable

from interpretrt.policy.errors import CodeRejected

MAX_CODE_CHARS = 60_000
POLICY_CLASS = "RacecarPolicy"
FEATURES_CLASS = "RacecarFeatures"

# Modules the code may import, and what `from <module> import <name>` may bring in.
ALLOWED_MODULES = frozenset({"torch", "torch.nn", "torch.nn.functional", "math"})
_FROM_IMPORTS: dict[str, frozenset[str] | None] = {
    "torch": frozenset({"nn", "Tensor"}),
    "torch.nn": frozenset({"functional", "Module", "Parameter"}),
    "torch.nn.functional": None,  # any public function
    "math": None,  # any public name
}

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
# Attribute names refused anywhere: torch's ways into files, processes, native code and other
# interpreters, and the string methods that reach attributes by name.
FORBIDDEN_ATTRIBUTES = frozenset({
    "save", "load", "from_file", "hub", "ops", "classes", "jit", "compile", "utils", "library",
    "cuda", "backends", "multiprocessing", "distributed", "package", "onnx", "export", "fx",
    "profiler", "storage", "untyped_storage", "UntypedStorage", "TypedStorage", "data_ptr",
    "tofile", "numpy", "dump", "dumps", "ctypes", "serialization", "compiler", "mps", "xpu",
    "futures", "overrides", "testing", "quantization", "ao", "share_memory_", "from_dlpack",
    "to_dlpack", "frombuffer", "set_num_threads", "set_num_interop_threads",
    "set_default_device", "format", "format_map", "load_state_dict", "register_forward_hook",
    "register_forward_pre_hook", "register_full_backward_hook", "register_backward_hook",
    "register_hook", "apply", "set_", "cpp", "mtia", "monitor", "signal", "sys", "os",
    "builtins", "importlib", "inspect", "platform", "glob", "threading", "warnings", "types",
    "functools", "dataclasses", "textwrap", "np", "optim", "accelerator", "amp", "attention",
    "autograd", "common_types", "func", "intrinsic", "masked", "nested", "parallel", "qat",
    "quantizable", "quantized", "quasirandom", "random", "return_types", "sparse",
    "torch_version", "version", "windows", "modules_to_load", "mro", "gi_frame", "f_globals",
    "f_back", "tb_frame", "cdll",
})
_ALLOWED_DECORATORS = frozenset({"staticmethod"})


def _reject(message: str, node: ast.AST | None = None) -> CodeRejected:
    line = getattr(node, "lineno", None) if node is not None else None
    text = f"Line {line}: {message}" if line else message
    return CodeRejected(text, line=line)


def validate_code(code: str, class_name: str = POLICY_CLASS) -> None:
    """Raise `CodeRejected` (one sentence with the line) unless the code passes the allow-list.

    `class_name` is `RacecarPolicy` for a structured policy, `RacecarFeatures` for the feature
    layer of the feature-MLP variant; either must subclass `nn.Module` and define `forward` with
    `self` and two inputs (tiles, indicators).
    """
    tree = _parse(code)
    aliases = _check_module_body(tree)
    _check_nodes(tree, aliases)
    _check_class(tree, aliases, class_name)
    _check_names(tree, aliases)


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
        return ast.parse(code)
    except SyntaxError as exc:
        raise CodeRejected(
            f"Line {exc.lineno}: the code is not valid Python ({exc.msg}).", line=exc.lineno
        ) from None
    except (RecursionError, MemoryError, ValueError):
        raise _reject("the code is too deeply nested to read; simplify its expressions.") from None


def _check_module_body(tree: ast.Module) -> dict[str, str]:
    """Check the top level; return the names the imports bind -> the module they stand for."""
    aliases: dict[str, str] = {}
    for index, node in enumerate(tree.body):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name not in ALLOWED_MODULES:
                    raise _bad_import(alias.name, node)
                if alias.asname:
                    aliases[alias.asname] = alias.name
                else:
                    root = alias.name.split(".")[0]
                    aliases[root] = root
        elif isinstance(node, ast.ImportFrom):
            _check_from_import(node, aliases)
        elif isinstance(node, ast.ClassDef):
            continue
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            _check_constant_assignment(node)
        elif isinstance(node, ast.Expr) and index == 0 and _is_str_constant(node.value):
            continue  # the module docstring
        elif isinstance(node, ast.Expr) and _is_str_constant(node.value):
            continue  # a stray string literal is inert
        elif isinstance(node, ast.FunctionDef):
            raise _reject(
                f"the function `{node.name}` is defined outside the class; make it a method "
                "of the policy class instead.",
                node,
            )
        else:
            raise _reject(
                "the module runs code at the top level; only imports, plain constants and the "
                "class definition may appear outside the class.",
                node,
            )
    return aliases


def _bad_import(name: str, node: ast.AST) -> CodeRejected:
    return _reject(
        f"the code imports `{name}`; only `torch`, `torch.nn`, `torch.nn.functional` and "
        "`math` may be imported.",
        node,
    )


def _check_from_import(node: ast.ImportFrom, aliases: dict[str, str]) -> None:
    module = node.module or ""
    if node.level:
        raise _bad_import("." * node.level + module, node)
    if module == "__future__" and all(a.name == "annotations" for a in node.names):
        return
    if module not in ALLOWED_MODULES:
        raise _bad_import(module, node)
    allowed = _FROM_IMPORTS[module]
    for alias in node.names:
        name = alias.name
        if name == "*":
            raise _reject(f"`from {module} import *` is not allowed; import names one by one.",
                          node)
        if name.startswith("_") or (allowed is not None and name not in allowed):
            raise _reject(
                f"the code imports `{name}` from `{module}`, which is not allowed; use "
                "`import torch`, `from torch import nn` or `import torch.nn.functional as F`.",
                node,
            )
        aliases[alias.asname or name] = f"{module}.{name}"


def _is_str_constant(node: ast.AST) -> bool:
    return isinstance(node, ast.Constant) and isinstance(node.value, str)


def _is_plain_constant(node: ast.AST) -> bool:
    """Literals and arithmetic on them (`2 * math.pi` included), tuples and lists of them."""
    if isinstance(node, ast.Constant):
        return True
    if isinstance(node, ast.UnaryOp):
        return _is_plain_constant(node.operand)
    if isinstance(node, ast.BinOp):
        return _is_plain_constant(node.left) and _is_plain_constant(node.right)
    if isinstance(node, ast.Tuple | ast.List):
        return all(_is_plain_constant(item) for item in node.elts)
    if isinstance(node, ast.Name):
        return True  # another constant; names are checked on their own
    if isinstance(node, ast.Attribute):
        return isinstance(node.value, ast.Name) and node.value.id == "math"
    return False


def _check_constant_assignment(node: ast.Assign | ast.AnnAssign) -> None:
    targets = node.targets if isinstance(node, ast.Assign) else [node.target]
    if not all(isinstance(target, ast.Name) for target in targets):
        raise _reject("only plain names may be assigned outside the class.", node)
    if node.value is None or not _is_plain_constant(node.value):
        raise _reject(
            "only plain constants (numbers, strings, tuples of them) may be assigned outside "
            "the class; build tensors and parameters inside `__init__`.",
            node,
        )


def _in_source_order(tree: ast.AST) -> list[ast.AST]:
    """Every node, the first in the source first, so a message names the first problem."""
    return sorted(ast.walk(tree), key=lambda n: (
        getattr(n, "lineno", 0), getattr(n, "col_offset", 0),
        getattr(n, "end_lineno", 0) or 0, getattr(n, "end_col_offset", 0) or 0))


def _check_nodes(tree: ast.Module, aliases: dict[str, str]) -> None:
    for node in _in_source_order(tree):
        if isinstance(node, ast.Import | ast.ImportFrom) and node not in tree.body:
            raise _reject("imports must be at the top of the module, not inside the class.", node)
        if isinstance(node, ast.Global | ast.Nonlocal):
            raise _reject("`global` and `nonlocal` are not allowed; keep state on `self`.", node)
        if isinstance(node, ast.Lambda):
            raise _reject("lambdas are not allowed; write the operation out or add a method.", node)
        if isinstance(node, ast.AsyncFunctionDef | ast.Await | ast.AsyncFor | ast.AsyncWith):
            raise _reject("asynchronous code is not allowed in a policy.", node)
        if isinstance(node, ast.Yield | ast.YieldFrom):
            raise _reject("generators (`yield`) are not allowed in a policy.", node)
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            _check_definition(node)
        if isinstance(node, ast.Attribute):
            _check_attribute(node)
        if isinstance(node, ast.Name):
            _check_dunder_name(node.id, node)
        if isinstance(node, ast.arg):
            _check_dunder_name(node.arg, node)
        if isinstance(node, ast.keyword) and node.arg is not None and node.arg.startswith("__"):
            raise _reject(f"the keyword `{node.arg}` is not allowed.", node)


def _check_definition(node: ast.FunctionDef | ast.ClassDef) -> None:
    if node.name.startswith("__") and node.name != "__init__":
        raise _reject(
            f"the name `{node.name}` is not allowed; only `__init__` may be defined with "
            "double underscores.",
            node,
        )
    for decorator in node.decorator_list:
        if not (isinstance(decorator, ast.Name) and decorator.id in _ALLOWED_DECORATORS):
            raise _reject(f"the decorator on `{node.name}` is not allowed.", decorator)
    if isinstance(node, ast.ClassDef):
        if node.keywords:
            raise _reject(f"the class `{node.name}` may not pass keywords such as a metaclass.",
                          node)
        for statement in node.body:
            if isinstance(statement, ast.FunctionDef | ast.Pass):
                continue
            if isinstance(statement, ast.AsyncFunctionDef):
                raise _reject("asynchronous code is not allowed in a policy.", statement)
            if isinstance(statement, ast.Expr) and _is_str_constant(statement.value):
                continue
            if isinstance(statement, ast.Assign | ast.AnnAssign):
                _check_constant_assignment(statement)
                continue
            raise _reject(
                f"the body of class `{node.name}` may hold only methods and plain constants.",
                statement,
            )


def _check_attribute(node: ast.Attribute) -> None:
    name = node.attr
    if name == "__init__":
        value = node.value
        is_super_call = (
            isinstance(value, ast.Call)
            and isinstance(value.func, ast.Name)
            and value.func.id == "super"
        )
        if is_super_call:
            return
        raise _reject(
            "`__init__` may only be reached as `super().__init__()`.", node
        )
    if name.startswith("__"):
        raise _reject(f"the attribute `{name}` is not allowed; double-underscore attributes "
                      "reach Python's internals.", node)
    if name.startswith("_") and not (isinstance(node.value, ast.Name) and node.value.id == "self"):
        raise _reject(f"the attribute `{name}` is not allowed; names starting with `_` are "
                      "private to torch.", node)
    on_self = isinstance(node.value, ast.Name) and node.value.id == "self"
    if name in FORBIDDEN_ATTRIBUTES and not on_self:  # `self.version` is the module's own
        raise _reject(
            f"the attribute `{name}` is not allowed in a policy (it can reach files, processes "
            "or native code); use plain tensor operations.",
            node,
        )


def _check_dunder_name(name: str, node: ast.AST) -> None:
    if name.startswith("__"):
        raise _reject(f"the name `{name}` is not allowed; double-underscore names reach "
                      "Python's internals.", node)


def _bound_names(tree: ast.Module) -> set[str]:
    """Every name the code itself binds: assignments, parameters, definitions, loop targets."""
    bound: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store | ast.Del):
            bound.add(node.id)
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.FunctionDef | ast.ClassDef | ast.ExceptHandler | ast.MatchAs
                        | ast.MatchStar) and node.name:
            bound.add(node.name)
    return bound


def _check_names(tree: ast.Module, aliases: dict[str, str]) -> None:
    bound = _bound_names(tree) | set(aliases)
    known = bound | SAFE_BUILTINS
    for node in _in_source_order(tree):
        if not (isinstance(node, ast.Name) and isinstance(node.ctx, ast.Load)):
            continue
        # A name the code binds itself is its own variable, whatever it is called.
        if node.id in FORBIDDEN_NAMES and node.id not in bound:
            raise _reject(f"`{node.id}` is not allowed in a policy; a policy may only compute "
                          "with tensors.", node)
        if node.id not in known:
            raise _reject(
                f"the name `{node.id}` is neither defined in the code nor an allowed built-in; "
                "define it, or use torch / math instead.",
                node,
            )


def _is_module_base(base: ast.expr, aliases: dict[str, str]) -> bool:
    """True for `nn.Module`, `torch.nn.Module` or `Module` imported from torch.nn."""
    dotted = _dotted(base)
    if dotted is None:
        return False
    head, _, rest = dotted.partition(".")
    resolved = aliases.get(head, head) + ("." + rest if rest else "")
    return resolved == "torch.nn.Module"


def _dotted(node: ast.expr) -> str | None:
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


def _check_class(tree: ast.Module, aliases: dict[str, str], class_name: str) -> None:
    classes = {node.name: node for node in tree.body if isinstance(node, ast.ClassDef)}
    for node in classes.values():
        if not node.bases or not all(
            _is_module_base(base, aliases) or (isinstance(base, ast.Name) and base.id in classes)
            for base in node.bases
        ):
            raise _reject(f"the class `{node.name}` must subclass `nn.Module`.", node)
    target = classes.get(class_name)
    if target is None:
        found = ", ".join(f"`{name}`" for name in classes) or "none"
        raise _reject(
            f"the code must define a class named `{class_name}(nn.Module)` (classes found: "
            f"{found})."
        )
    methods = {stmt.name: stmt for stmt in target.body if isinstance(stmt, ast.FunctionDef)}
    forward = methods.get("forward")
    if forward is None:
        raise _reject(f"the class `{class_name}` has no `forward(self, tiles, indicators)` "
                      "method.", target)
    args = forward.args
    positional = [a.arg for a in (*args.posonlyargs, *args.args)]
    if args.vararg or args.kwarg or args.kwonlyargs or len(positional) != 3:
        raise _reject(
            f"`forward` must take exactly `(self, tiles, indicators)`, not "
            f"`({', '.join(_signature_names(args))})`.",
            forward,
        )
    if positional[0] != "self":
        raise _reject("the first argument of `forward` must be `self`.", forward)


def _signature_names(args: ast.arguments) -> Iterable[str]:
    yield from (a.arg for a in (*args.posonlyargs, *args.args))
    if args.vararg:
        yield "*" + args.vararg.arg
    yield from (a.arg for a in args.kwonlyargs)
    if args.kwarg:
        yield "**" + args.kwarg.arg
