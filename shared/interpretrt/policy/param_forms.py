"""How each parameter of a structure enters its computation: signed, or through a sign-free form.

A weight the code only ever reads as ``torch.abs(self.w)``, ``softplus(self.w)``,
``torch.exp(self.w)`` or ``self.w ** 2`` has no meaningful sign: the stored value may be negative
while the weight the structure uses is positive. Two consumers need to know:

* the sign-flip warnings (`interpretrt.policy.summary`, `interpretrt.bench.learn`): such a weight
  can never "push the other way", so it is never reported as flipped;
* the strategy summary, which shows the value the structure uses (softplus(-3.2) = 0.04), not the
  stored one.

`parameter_forms(code)` reads the forms from the code (its syntax tree: nothing is run);
`forms_from_text(text, names)` is the fallback when only the `[Connections]` prose is at hand (the
gateway reads an artefact's header, never its code): a name written as ``softplus(w)``, ``exp(w)``,
``abs(w)`` or ``|w|`` there. `effective_value(form, value)` turns a stored number into the used
one (for a square, the magnitude: ``1 / (v * v)`` still means a speed v). Pure text work, no
torch.
"""

from __future__ import annotations

import ast
import math
import re
from collections.abc import Iterable

from interpretrt.policy import parsing

#: The forms in which a parameter's sign does not matter.
SIGN_FREE = frozenset({"abs", "softplus", "exp", "square", "mixed"})
#: Calls that make a value sign-free, by the last part of their dotted name.
_CALLS = {"abs": "abs", "softplus": "softplus", "exp": "exp", "square": "square"}
_METHODS = {"abs": "abs", "exp": "exp", "square": "square"}


def effective_value(form: str, value: float) -> float:
    """The number the structure computes with, for a parameter stored as `value`.

    ('mixed' and 'signed' values are returned as they are.)
    """
    if form == "abs":
        return abs(value)
    if form == "softplus":
        # log(1 + e^v), written so that neither a large nor a very negative v overflows
        return max(value, 0.0) + math.log1p(math.exp(-abs(value)))
    if form == "exp":
        return math.exp(min(value, 700.0))
    if form == "square":
        # the code squares it (1 / v^2), but its name stands for v: the magnitude is what is meant
        return abs(value)
    return value


def is_sign_free(form: str | None) -> bool:
    return form in SIGN_FREE


def _dotted(node: ast.AST) -> str:
    """`torch.nn.functional.softplus` for an attribute chain, '' for anything else."""
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return ""


def _self_attribute(node: ast.AST) -> str | None:
    if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
            and node.value.id == "self"):
        return node.attr
    return None


def _parents(tree: ast.AST) -> dict[ast.AST, ast.AST]:
    return {child: parent for parent in ast.walk(tree) for child in ast.iter_child_nodes(parent)}


def _form_of_use(node: ast.AST, parents: dict[ast.AST, ast.AST]) -> str:
    """The form in which one read of a value (`node`) is used: 'signed' unless it is wrapped."""
    parent = parents.get(node)
    # torch.abs(self.w), nn.functional.softplus(self.w), F.softplus(self.w), abs(self.w)
    if isinstance(parent, ast.Call) and parent.args and parent.args[0] is node:
        name = _dotted(parent.func).rsplit(".", 1)[-1]
        if name in _CALLS and len(parent.args) == 1:
            # softplus(w, beta=2) is sign-free too, but not the softplus effective_value knows
            return "mixed" if parent.keywords else _CALLS[name]
    # self.w.abs(), self.w.exp()
    if isinstance(parent, ast.Attribute) and parent.attr in _METHODS:
        call = parents.get(parent)
        if isinstance(call, ast.Call) and call.func is parent and not call.args:
            return _METHODS[parent.attr]
    # self.w ** 2 (any even integer power)
    if (isinstance(parent, ast.BinOp) and isinstance(parent.op, ast.Pow) and parent.left is node
            and isinstance(parent.right, ast.Constant) and isinstance(parent.right.value, int)
            and parent.right.value % 2 == 0):
        return "square"
    # self.w * self.w
    if (isinstance(parent, ast.BinOp) and isinstance(parent.op, ast.Mult)
            and ast.dump(parent.left) == ast.dump(parent.right)):
        return "square"
    return "signed"


def _combine(forms: Iterable[str]) -> str:
    seen = set(forms)
    if not seen or "signed" in seen:
        return "signed"
    return seen.pop() if len(seen) == 1 else "mixed"


def parameter_forms(code: str) -> dict[str, str]:
    """Attribute name -> form for every ``self.<name>`` the code reads outside ``__init__``.

    The form is 'signed' when any read uses the value as it is, else the one sign-free form every
    read shares ('abs', 'softplus', 'exp', 'square'), or 'mixed' for several. A read that is
    first given a local name (``w = self.w``) is followed through that name, once. Code that does
    not parse gives {} (nothing is known, so nothing is called sign-free).
    """
    try:
        tree = parsing.parse(code)
    except (SyntaxError, ValueError):
        return {}
    parents = _parents(tree)
    uses: dict[str, list[str]] = {}
    for function in ast.walk(tree):
        if not isinstance(function, ast.FunctionDef) or function.name == "__init__":
            continue
        aliases = _aliases(function)
        for node in ast.walk(function):
            name = _self_attribute(node)
            if name is None or not isinstance(getattr(node, "ctx", None), ast.Load):
                continue
            alias = aliases.get(id(node))
            if alias is None:
                uses.setdefault(name, []).append(_form_of_use(node, parents))
                continue
            reads = [n for n in ast.walk(function)
                     if isinstance(n, ast.Name) and n.id == alias and isinstance(n.ctx, ast.Load)]
            uses.setdefault(name, []).extend(_form_of_use(n, parents) for n in reads)
    return {name: _combine(forms) for name, forms in uses.items()}


def _aliases(function: ast.FunctionDef) -> dict[int, str]:
    """id(the `self.w` node) -> local name for plain ``name = self.w`` statements whose name is
    assigned only there (anything else is not followed: the read then counts as signed)."""
    assigned: dict[str, int] = {}
    for node in ast.walk(function):
        if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            assigned[node.id] = assigned.get(node.id, 0) + 1
    found = {}
    for node in ast.walk(function):
        if (isinstance(node, ast.Assign) and len(node.targets) == 1
                and isinstance(node.targets[0], ast.Name) and _self_attribute(node.value)
                and assigned.get(node.targets[0].id) == 1):
            found[id(node.value)] = node.targets[0].id
    return found


_TEXT_FORMS = (("softplus", r"softplus\s*\(\s*(?:self\.)?{name}\s*\)"),
               ("exp", r"\bexp\s*\(\s*(?:self\.)?{name}\s*\)"),
               ("abs", r"\babs\s*\(\s*(?:self\.)?{name}\s*\)"),
               ("abs", r"\|\s*(?:self\.)?{name}\s*\|"))


def forms_from_text(text: str, names: Iterable[str]) -> dict[str, str]:
    """Name -> sign-free form for the names the prose writes wrapped (e.g. ``softplus(w)``).

    A fallback for when the code is not at hand: a name never written so is left out (its form is
    unknown, and unknown counts as signed).
    """
    forms: dict[str, str] = {}
    for name in names:
        found = {form for form, pattern in _TEXT_FORMS
                 if re.search(pattern.format(name=re.escape(name)), text or "")}
        if found:
            forms[name] = found.pop() if len(found) == 1 else "mixed"
    return forms
