"""The policy runtime: load structure code into a module, call it on batches, act in numpy.

* `load_structure(code)` execs validated code with restricted built-ins and only torch / nn / F /
  math importable, and returns an instance of its policy class. It refuses to run outside a
  sandbox child (`sandbox.in_sandbox()`): the host process never executes structure code.
* `PolicyModel` wraps any module so that it maps `(B, 8, 7), (B, 7) -> (B, 3)`: code written for
  batches is called directly, code written for one sample is run under `torch.func.vmap` (or, if
  vmap cannot trace it, one sample at a time, which is slow but correct).
* `as_batch_policy(module)` turns a module into a `BatchPolicy` (numpy in and out, no grad,
  actions clipped to the action box); `loading.load_batch_policy(artifact)` does so for a saved
  artefact.
"""

from __future__ import annotations

import builtins
import importlib
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from torch import nn

from interpretrt.carracing.spaces import (
    ACTION_HIGH,
    ACTION_LOW,
    N_ACTIONS,
    N_INDICATORS,
    N_TILE_FEATURES,
    N_TILES_AHEAD,
)
from interpretrt.policy.errors import SandboxError, reportable
from interpretrt.policy.sandbox import STRUCTURE_FILENAME, in_sandbox
from interpretrt.policy.validation import (
    ALLOWED_MODULES,
    POLICY_CLASS,
    SAFE_BUILTINS,
    validate_code,
)

BatchPolicy = Callable[[np.ndarray, np.ndarray], np.ndarray]
CALL_MODES = ("batched", "vmap", "loop")


def _restricted_import(
    name: str, globals_: Any = None, locals_: Any = None, fromlist: Any = (), level: int = 0
) -> Any:
    # torch's C++ side imports its own submodules (e.g. torch.storage) through the builtins of
    # the running frame, so torch.* must pass; the validator still limits what code may import.
    allowed = name in ALLOWED_MODULES or name == "__future__" or name.startswith("torch.")
    if level != 0 or not allowed:
        raise ImportError(f"importing {name!r} is not allowed in a policy")
    module = importlib.import_module(name)
    if fromlist:
        return module
    return importlib.import_module(name.partition(".")[0])


def _quiet_print(*_args: Any, **_kwargs: Any) -> None:
    """Structure code may print while debugging; in the sandbox that goes nowhere."""


def restricted_builtins() -> dict[str, Any]:
    """The built-ins structure code gets: the validator's allow-list and class machinery."""
    table = {name: getattr(builtins, name) for name in SAFE_BUILTINS if hasattr(builtins, name)}
    table["print"] = _quiet_print
    table["__build_class__"] = builtins.__build_class__
    table["__import__"] = _restricted_import
    return table


def exec_structure(code: str, class_name: str = POLICY_CLASS, validate: bool = True) -> type:
    """Exec the code in a fresh restricted namespace and return its class `class_name`.

    `validate=False` is for the sandbox's own containment tests only: they prove the limits hold
    even for code the validator would refuse.
    """
    if not in_sandbox():
        raise SandboxError(
            "Structure code may only be loaded inside a sandbox process; call it through "
            "interpretrt.policy.sandbox.run_sandboxed."
        )
    if validate:
        validate_code(code, class_name=class_name)
    namespace: dict[str, Any] = {
        "__builtins__": restricted_builtins(),
        "__name__": "interpret_structure",
    }
    exec(compile(code, STRUCTURE_FILENAME, "exec"), namespace)  # noqa: S102 - sandboxed
    found = namespace.get(class_name)
    if not (isinstance(found, type) and issubclass(found, nn.Module)):
        raise reportable("structure.no_class", class_name=class_name)
    return found


def load_structure(code: str, class_name: str = POLICY_CLASS, validate: bool = True) -> nn.Module:
    """Instantiate the structure's class (float32 parameters) inside a sandbox child."""
    module: nn.Module = exec_structure(code, class_name, validate=validate)()
    return module.float()


def probe_inputs(batch: int = 5, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Plausible random inputs in the documented ranges, for deciding how to call a module."""
    generator = torch.Generator().manual_seed(seed)
    tiles = (torch.rand(batch, N_TILES_AHEAD, N_TILE_FEATURES, generator=generator) - 0.5) * 0.6
    tiles[:, :, 1] = torch.linspace(0.05, 0.6, N_TILES_AHEAD)
    tiles[:, :, 6] = (torch.rand(batch, N_TILES_AHEAD, generator=generator) > 0.7).float()
    indicators = (torch.rand(batch, N_INDICATORS, generator=generator) - 0.5) * 0.4
    indicators[:, 0] = torch.rand(batch, generator=generator) * 0.8
    return tiles, indicators


def _output_ok(out: Any, batch: int, width: int | None) -> bool:
    if not isinstance(out, torch.Tensor) or out.ndim != 2 or out.shape[0] != batch:
        return False
    return width is None or out.shape[1] == width


def detect_call_mode(module: nn.Module, width: int | None = N_ACTIONS) -> str:
    """`batched` if the module maps a batch to `(B, width)`, else `vmap`, else `loop`.

    `width=None` accepts any output width (a feature layer). Raises `StructureFailed` when no
    way of calling gives the right shape, naming the shape that came out.
    """
    tiles, indicators = probe_inputs()
    batch = tiles.shape[0]
    first_error: Exception | None = None
    first_shape: tuple[int, ...] | None = None
    for mode in CALL_MODES:
        try:
            out = call_module(module, mode, tiles, indicators)
        except (MemoryError, RecursionError):
            raise  # no other way of calling will do better
        except Exception as exc:  # noqa: BLE001 - each mode may fail; the first error is kept
            first_error = first_error or exc
            continue
        if _output_ok(out, batch, width):
            return mode
        if first_shape is None:
            first_shape = tuple(int(n) for n in getattr(out, "shape", ()))
    if first_shape is None and first_error is not None:
        raise first_error  # the batched call's own error, with its line in the structure
    want, one = (f"(B, {width})", f"({width},)") if width else ("(B, F)", "(F,)")
    shape = "(" + ", ".join(str(n) for n in (first_shape or ())[:6]) + ")"
    raise reportable("structure.bad_output", want=want, one=one, shape=shape)


def call_module(
    module: nn.Module, mode: str, tiles: torch.Tensor, indicators: torch.Tensor
) -> torch.Tensor:
    """Call the module on a batch the way `mode` says; the result is float32."""
    if mode == "batched":
        out = module(tiles, indicators)
    elif mode == "vmap":
        out = torch.func.vmap(module, in_dims=(0, 0))(tiles, indicators)
    elif mode == "loop":
        out = torch.stack([module(t, i) for t, i in zip(tiles, indicators, strict=True)])
    else:
        raise ValueError(f"call mode must be one of {CALL_MODES}, not {mode!r}")
    if not isinstance(out, torch.Tensor):
        raise reportable("structure.not_tensor", type_name=_type_name(out))
    return out.float() if out.dtype != torch.float32 else out


class PolicyModel(nn.Module):
    """Any policy module behind one batched call: (B, 8, 7), (B, 7) -> (B, 3)."""

    def __init__(self, core: nn.Module, mode: str | None = None) -> None:
        super().__init__()
        self.core = core
        self.mode = mode or detect_call_mode(core)

    def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
        return call_module(self.core, self.mode, tiles, indicators)


def _type_name(value: Any) -> str:
    name = type(value).__name__
    return name if isinstance(name, str) and name.isidentifier() and len(name) < 64 else "value"


def clip_actions(actions: np.ndarray) -> np.ndarray:
    """Clip a (B, 3) array into the action box (steer [-1, 1], gas and brake [0, 1])."""
    clipped: np.ndarray = np.clip(actions, ACTION_LOW, ACTION_HIGH).astype(np.float32,
                                                                           copy=False)
    return clipped


def as_batch_policy(model: nn.Module) -> BatchPolicy:
    """Wrap a (B, 8, 7), (B, 7) -> (B, 3) module as a numpy `BatchPolicy` (no grad, clipped).

    A single observation ((8, 7), (7,)) is accepted too and gives a (3,) action. A non-finite
    action is passed through unclipped (NaN) so the caller can treat it as the policy's error.
    """
    model.eval()

    def policy(tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        single = np.ndim(tiles) == 2
        t = torch.as_tensor(np.asarray(tiles, dtype=np.float32))
        i = torch.as_tensor(np.asarray(indicators, dtype=np.float32))
        if single:
            t, i = t.unsqueeze(0), i.unsqueeze(0)
        with torch.no_grad():
            out = model(t, i).numpy()
        actions = clip_actions(out)
        return actions[0] if single else actions

    return policy
