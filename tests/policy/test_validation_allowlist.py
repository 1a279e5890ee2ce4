"""The allow-list itself: every benign structure in the repository passes, the known holes are
closed with a readable sentence naming the line, and the lists hold on the installed torch."""

from __future__ import annotations

import ast
import importlib
import itertools
import math
import re
import textwrap
import types
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import torch
import torch.nn.functional as F
from torch import nn

from interpretrt.bench.learn_structures import PROTOTYPES
from interpretrt.policy import validation
from interpretrt.policy.errors import CodeRejected
from interpretrt.policy.validation import (
    ALLOWED_ATTRIBUTES,
    ALLOWED_PATHS,
    FEATURES_CLASS,
    POLICY_CLASS,
    PREFIX_MODULES,
    validate_code,
)
from interpretrt.restructurer.concepts import CONCEPTS
from interpretrt.restructurer.features import OfflineFeatureLayer
from interpretrt.restructurer.offline import OfflineRestructurer

ROOT = Path(__file__).resolve().parents[2]
FENCE = re.compile(r"^(?:```|~~~)[ \t]*(?:py|python)?[ \t]*\n(.*?)^(?:```|~~~)", re.M | re.S)
CLASS = re.compile(r"^class (RacecarPolicy|RacecarFeatures)\(", re.M)
# Test files whose structure code is hostile on purpose (test_checks.py patches torch with the
# validator switched off), and the hostile corpus, whose benign samples are read by name.
HOSTILE_FILES = {"test_validation.py", "test_validation_allowlist.py", "test_sandbox.py",
                 "test_checks.py"}
HOSTILE_DIRS = {"hostile"}


# --- every benign structure in the repository passes ----------------------------------------


def class_of(code: str) -> str:
    match = CLASS.search(code)
    return match.group(1) if match else POLICY_CLASS


def embedded_structures(path: Path) -> Iterator[str]:
    """Structure code held in the string constants of a Python file (bare, or fenced in a reply)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and CLASS.search(
                node.value):
            for code in FENCE.findall(node.value) or [node.value]:
                if "def forward" in code:
                    yield code


def repository_structures() -> dict[str, str]:
    """name -> code for every hand-written structure: samples, tests, benches, the prompts."""
    found: dict[str, str] = {}
    files = [*sorted((ROOT / "tests").rglob("*.py")), ROOT / "shared/interpretrt/bench/train.py"]
    for path in files:
        if path.name in HOSTILE_FILES or HOSTILE_DIRS & set(path.relative_to(ROOT).parts):
            continue
        if path.parent.name == "samples":
            found[str(path.relative_to(ROOT))] = path.read_text()
            continue
        for index, code in enumerate(embedded_structures(path)):
            found[f"{path.relative_to(ROOT)}#{index}"] = code
    for path in sorted((ROOT / "tests/hostile/corpus").glob("benign_*.py")):
        found[str(path.relative_to(ROOT))] = path.read_text()
    for name, code in PROTOTYPES.items():
        found[f"prototype {name}"] = code
    lander = FENCE.findall((ROOT / "prompts/example_lander_model.md").read_text())[0]
    # The prompt's worked example is another task's policy: give it this task's names.
    found["prompts/example_lander_model.md"] = lander.replace(
        "class LanderPolicy", "class RacecarPolicy").replace(
        "def forward(self, obs):", "def forward(self, obs, indicators):")
    return found


REPOSITORY = repository_structures()


def test_the_repository_scan_finds_the_known_structures() -> None:
    names = " ".join(REPOSITORY)
    for expected in ("samples/lane_keeper.py", "sample_code.py", "test_compiled_step.py",
                     "test_feature_layer.py", "bench/train.py", "example_lander_model.md"):
        assert expected in names, expected
    assert len(REPOSITORY) >= 10 + len(PROTOTYPES)


@pytest.mark.parametrize("name", sorted(REPOSITORY))
def test_repository_structures_pass(name: str) -> None:
    code = REPOSITORY[name]
    validate_code(code, class_name=class_of(code))


def offline_codes() -> Iterator[tuple[str, str]]:
    """(code, class) for every subset of the concepts, from both offline generators."""
    policy = OfflineRestructurer(use_embedding=False)
    features = OfflineFeatureLayer(use_embedding=False)
    examples = [concept.examples[0] for concept in CONCEPTS]
    seen: set[str] = set()
    for size in range(len(examples) + 1):
        for subset in itertools.combinations(examples, size):
            for code, name in ((policy.restructure(subset).code, POLICY_CLASS),
                               (features.restructure(subset).code, FEATURES_CLASS)):
                if code not in seen:
                    seen.add(code)
                    yield code, name


def test_every_offline_structure_and_feature_layer_passes() -> None:
    count = 0
    for code, name in offline_codes():
        validate_code(code, class_name=name)
        count += 1
    assert count > 100  # the concepts really combine into many distinct modules


# New samples in the idioms LLMs write.
LAYERS_AND_INIT = '''
import math

import torch
import torch.nn as nn
import torch.nn.functional as F


class RacecarPolicy(nn.Module):
    """A small learned head on hand-picked features, initialised gently."""

    def __init__(self):
        super().__init__()
        self.encoder = nn.Sequential(
            nn.Linear(4, 16),
            nn.ReLU(),
            nn.Linear(16, 8),
            nn.Tanh(),
        )
        self.heads = nn.ModuleList([nn.Linear(8, 1) for _ in range(3)])
        with torch.no_grad():
            for head in self.heads:
                head.weight.fill_(0.1)
                head.bias.zero_()
        nn.init.constant_(self.encoder[0].bias, 0.0)
        nn.init.xavier_uniform_(self.encoder[2].weight, gain=nn.init.calculate_gain("tanh"))
        self.register_buffer("gain", torch.tensor([1.0, 0.5, 0.5]))

    def features(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
        near_x = tiles[:, :3, 0].mean(dim=1)
        heading = tiles[:, 1:5, 4].mean(dim=1)
        corner = tiles[..., 6].max(dim=1).values
        speed = indicators[:, 0]
        return torch.stack([near_x, heading, corner, speed], dim=-1)

    def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
        hidden = F.relu(self.encoder(self.features(tiles, indicators)))
        raw = torch.cat([head(hidden) for head in self.heads], dim=1) * self.gain
        steer = torch.tanh(raw[:, 0] * math.pi / 2)
        gas = torch.sigmoid(raw[:, 1])
        brake = torch.sigmoid(raw[:, 2]) * 0.8
        return torch.stack([steer, gas, brake], dim=1)
'''

VECTORS_AND_WHERE = '''
import math
import torch
from torch import nn
import torch.nn.functional as F

LOOKAHEAD_TILES = 4
GRASS_SPEED = 0.3


class RacecarPolicy(nn.Module):
    def __init__(self):
        super(RacecarPolicy, self).__init__()
        self.tile_weights = nn.Parameter(torch.linspace(0.4, 0.1, LOOKAHEAD_TILES))
        self.w_heading = nn.Parameter(torch.full((LOOKAHEAD_TILES,), -0.1))
        self.mix = nn.Parameter(torch.eye(3) * 0.5)
        self.v_straight = nn.Parameter(torch.tensor(0.8))
        self.v_corner = nn.Parameter(torch.tensor(0.45))
        self.softness = nn.Parameter(torch.tensor(0.1))

    def forward(self, tiles, indicators):
        batch = tiles.shape[0]
        x = tiles[:, :LOOKAHEAD_TILES, 0]
        theta = tiles[:, :LOOKAHEAD_TILES, 4]
        steer_raw = torch.einsum("bt,t->b", x, self.tile_weights) + theta @ self.w_heading
        curvature = torch.abs(tiles[:, :, 3]).amax(dim=-1)
        on_grass = indicators[:, 5] > 0.5
        target = torch.where(curvature > 0.3, self.v_corner, self.v_straight)
        target = torch.where(on_grass, GRASS_SPEED * torch.ones_like(target), target)
        error = target - indicators[:, 0]
        pedals = F.softplus(torch.stack([error, -error], dim=1) / self.softness.clamp(min=1e-3))
        mixed = torch.cat([steer_raw.unsqueeze(-1), pedals], dim=-1) @ self.mix
        steer = torch.clamp(mixed[:, 0] * math.pi / 4, -1.0, 1.0)
        gas = mixed[:, 1].clamp(0.0, 1.0)
        brake = mixed[:, 2].clamp(0.0, 1.0)
        assert batch == steer.shape[0], f"lost the batch: {steer.shape}"
        return torch.stack((steer, gas, brake), dim=1)
'''

HELPERS_AND_BUFFERS = '''
import torch
from torch import nn
from torch.nn import functional as F


class RacecarPolicy(nn.Module):
    SLOTS = {"x": 0, "kappa": 3, "theta": 4}

    def __init__(self, n_tiles: int = 8):
        super().__init__()
        self.n_tiles = n_tiles
        self.gains = nn.ParameterDict({
            "offset": nn.Parameter(torch.tensor(0.3)),
            "heading": nn.Parameter(torch.tensor(-0.2)),
        })
        self.register_buffer("discount", 0.8 ** torch.arange(n_tiles, dtype=torch.float32))
        self.speed_gain = nn.Parameter(torch.tensor(2.0))
        self.target = nn.Parameter(torch.tensor(0.6))

    @staticmethod
    def soft_clip(value, low, high):
        return low + (high - low) * torch.sigmoid(value)

    def slot(self, tiles, name):
        return tiles[:, : self.n_tiles, self.SLOTS[name]]

    def forward(self, tiles, indicators):
        if tiles.dim() != 3:
            raise ValueError(f"expected (B, 8, 7) tiles, got {tuple(tiles.shape)}")
        weights = self.discount / self.discount.sum()
        terms = []
        for key, slot_name in zip(["offset", "heading"], ["x", "theta"]):
            terms.append(self.gains[key] * (self.slot(tiles, slot_name) * weights).sum(dim=1))
        steer = self.soft_clip(sum(terms), -1.0, 1.0)
        bend = self.slot(tiles, "kappa").abs().max(dim=1).values
        error = (self.target * (1.0 - 0.5 * bend) - indicators[:, 0]) * self.speed_gain
        gas = F.relu(error).clamp(max=1.0)
        brake = F.relu(-error).clamp(max=1.0)
        return torch.stack([steer, gas, brake], dim=1)
'''

QUALIFIED_FEATURES = '''
import math

import torch
import torch.nn.functional


class RacecarFeatures(torch.nn.Module):
    def __init__(self):
        super().__init__()
        self.corner_dist = torch.nn.Parameter(torch.tensor(0.5, dtype=torch.float32))
        self.tile_mix = torch.nn.Linear(8, 2, bias=False)
        torch.nn.init.normal_(self.tile_mix.weight, mean=0.0, std=0.05)
        with torch.no_grad():
            self.tile_mix.weight[0].copy_(torch.linspace(0.2, 0.0, 8))

    def forward(self, tiles, indicators):
        x, theta, dist, border = (tiles[..., i] for i in (0, 4, 5, 6))
        speed = indicators[:, 0]
        mixed = self.tile_mix(x)
        closeness = torch.nn.functional.relu(1.0 - dist / self.corner_dist.abs())
        kerb_near = (border * closeness).max(dim=1).values
        nearest_kerb = torch.argmax(border * closeness, dim=1).float() / 7.0
        spread = torch.linalg.vector_norm(x - x.mean(dim=1, keepdim=True), dim=1)
        heading_deg = theta[:, 0] * 180.0 / math.pi
        features = [speed, x[:, 0], theta[:, 0], mixed[:, 0], mixed[:, 1], kerb_near,
                    nearest_kerb, spread, heading_deg / 90.0]
        return torch.stack(features, dim=1)
'''

NEW_SAMPLES = {"layers and init": LAYERS_AND_INIT, "vectors and where": VECTORS_AND_WHERE,
               "helpers and buffers": HELPERS_AND_BUFFERS, "qualified features": QUALIFIED_FEATURES}


@pytest.mark.parametrize("name", list(NEW_SAMPLES))
def test_new_llm_style_samples_pass(name: str) -> None:
    code = NEW_SAMPLES[name]
    validate_code(code, class_name=class_of(code))


@pytest.mark.parametrize("name", list(NEW_SAMPLES))
def test_new_samples_really_run(name: str) -> None:
    """They are real PyTorch, not just text the validator likes: (B, 8, 7), (B, 7) -> (B, k)."""
    code = NEW_SAMPLES[name]
    namespace: dict[str, Any] = {}
    exec(compile(code, name, "exec"), namespace)  # noqa: S102 - the test's own trusted text
    module = namespace[class_of(code)]()
    out = module(torch.rand(5, 8, 7), torch.rand(5, 7))
    assert out.shape[0] == 5 and torch.isfinite(out).all()


# --- the known holes are closed -------------------------------------------------------------

HEADER = "import math\nimport torch\nfrom torch import nn\nimport torch.nn.functional as F\n\n"


def policy(forward: str, init: str = "", extra: str = "") -> str:
    """A RacecarPolicy with `forward` (and `init`, `extra` methods) bodies, indented for you."""
    def block(text: str, indent: str) -> str:
        return textwrap.indent(textwrap.dedent(text).strip("\n"), indent) + "\n"
    return HEADER + (
        "class RacecarPolicy(nn.Module):\n"
        "    def __init__(self):\n"
        "        super().__init__()\n"
        "        self.w = nn.Parameter(torch.tensor(0.1))\n"
        "        self.fc = nn.Linear(7, 3)\n"
        + (block(init, "        ") if init else "")
        + "\n    def forward(self, tiles, indicators):\n"
        + block(forward, "        ")
        + (block(extra, "    ") if extra else "")
    )


R = "return tiles[:, 0, :3]"

HOLES = {
    # 1. `self` rebound, or bound where it is not the method's own
    "assign to self": (policy(f"self = tiles  # <-\n{R}"), "`self` may only be"),
    "self as loop target": (policy(f"for self in [tiles]:  # <-\n    pass\n{R}"),
                            "`self` may only be"),
    "self as with target": (policy(f"with torch.no_grad() as self:  # <-\n    pass\n{R}"),
                            "`self` may only be"),
    "self as except target": (policy(f"try:\n    pass\nexcept Exception as self:  # <-\n"
                                     f"    pass\n{R}"), "`self` may only be"),
    "self as comprehension target": (policy(f"parts = [0 for self in range(3)]  # <-\n{R}"),
                                     "`self` may only be"),
    "self as walrus target": (policy(f"if (self := tiles) is not None:  # <-\n    pass\n{R}"),
                              "`self` may only be"),
    "self augmented": (policy(f"self += 1  # <-\n{R}"), "`self` may only be"),
    "del self": (policy(f"del self  # <-\n{R}"), "`self` may only be"),
    "self as a static method's parameter": (policy(R, extra='''
        @staticmethod
        def leak(self):  # <-
            return self.storage
    '''), "`self` may only be"),
    "self as a later parameter": (policy(R, extra='''
        def leak(tensor, self):  # <-
            return self._modules
    '''), "must be `self`"),
    "self in a nested function": (policy(f"def inner(self):  # <-\n    return self\n{R}"),
                                  "`self` may only be"),
    "self keyword-only": (policy(R, extra='''
        def leak(other, *, self=None):  # <-
            return self
    '''), "must be `self`"),
    "self imported": ("import torch as self  # <-\n" + policy(R), "`self` may not be the name"),
    "self in a static method body": (policy(R, extra='''
        @staticmethod
        def leak(tensor):
            return self.fc  # <-
    '''), "`self` is only defined inside a method"),
    "method called through the class": (policy("return RacecarPolicy.helper(tiles)  # <-", extra='''
        def helper(self):
            return self.w
    '''), "may only be read as `self.helper`"),
    "method named after a tensor attribute": (policy(R, extra='''
        def values(self):  # <-
            return self.w
    '''), "has the name of a tensor attribute"),
    "self in a default": (policy(R, extra='''
        def helper(self, scale=self.w):  # <-
            return scale
    '''), "`self` is only defined inside a method"),
    # 2. match reads attributes by name in class patterns
    "match class pattern": (policy(f'''
        match tiles:  # <-
            case object(__class__=cls):
                pass
        {R}'''), "`match` statements are not allowed"),
    "match plain": (policy(f"match 1:  # <-\n    case _:\n        pass\n{R}"),
                    "`match` statements"),
    # 3. modules reached through attribute chains
    "torch.functional.operator": (
        policy(f"torch.functional.operator.attrgetter('x')  # <-\n{R}"), "`torch.functional`"),
    "nn.modules.module.weakref": (policy(f"nn.modules.module.weakref  # <-\n{R}"),
                                  "`nn.modules` is not one of the torch names"),
    "torch.nn.modules": (policy(f"m = torch.nn.modules  # <-\n{R}"), "`torch.nn.modules`"),
    "F.torch": (policy(f"t = F.torch  # <-\n{R}"), "`F.torch` is not one of the torch names"),
    "math.sys": (policy(f"s = math.sys  # <-\n{R}"), "`math.sys` is not one of the math names"),
    "torch.Tensor.__subclasses__": (policy(f"torch.Tensor.__subclasses__()  # <-\n{R}"),
                                    "`__subclasses__`"),
    "torch.nn.functional.relu attribute": (
        policy(f"g = F.relu.__globals__  # <-\n{R}"), "`__globals__`"),
    "module assigned": (policy(f"layers = torch.nn  # <-\n{R}"), "`torch.nn` is a module"),
    "module passed": (policy(f"print(F)  # <-\n{R}"), "`F` is a module"),
    "module returned": (policy("return nn.init  # <-"), "`nn.init` is a module"),
    "module subscripted": (policy(f"x = math['pi']  # <-\n{R}"), "`math` is a module"),
    "module in a list": (policy(f"mods = [torch]  # <-\n{R}"), "`torch` is a module"),
    "module as base": (HEADER + "class RacecarPolicy(torch):  # <-\n"
                       "    def forward(self, tiles, indicators):\n        return tiles\n",
                       "`torch` is a module"),
    "from torch import functional": ("from torch import functional  # <-\n" + policy(R),
                                     "`functional` from `torch`"),
    "from torch.nn import modules": ("from torch.nn import modules  # <-\n" + policy(R),
                                     "`modules` from `torch.nn`"),
    "import torch.nn.init": ("import torch.nn.init  # <-\n" + policy(R), "imports"),
    "import torch.functional": ("import torch.functional as tf  # <-\n" + policy(R),
                                "imports `torch.functional`"),
    "grad graph": (policy("return tiles.grad_fn.next_functions  # <-"), "`grad_fn`"),
    "tensor.type by name": (policy("return tiles.type('torch.DoubleTensor')  # <-"),
                            "`type`"),
    "storage": (policy("return tiles.untyped_storage()  # <-"), "`untyped_storage`"),
    "hook": (policy(f"self.w.register_hook(print)  # <-\n{R}"), "`register_hook`"),
    "module apply": (policy(f"self.apply(print)  # <-\n{R}"), "`self.apply` is part of"),
    "module internals": (policy("return self._modules  # <-"), "`self._modules` is part of"),
    "load_state_dict": (policy(f"self.load_state_dict({{}})  # <-\n{R}"), "`self.load_state"),
    "the code's name on another object": (policy(f"tiles.w  # <-\n{R}"),
                                          "may only be read as `self.w`"),
    "str.format": (policy(f"s = '{{0.__class__}}'.format(tiles)  # <-\n{R}"), "`format`"),
    "str.format_map": (policy(f"s = '{{x}}'.format_map({{}})  # <-\n{R}"), "`format_map`"),
    "f-string expression": (policy(f"s = f'{{tiles.__class__}}'  # <-\n{R}"), "`__class__`"),
    "f-string numpy": (policy(f"s = f'{{tiles.numpy()}}'  # <-\n{R}"), "`numpy`"),
    # 4. attribute stores and deletes other than self.<name>
    "patch torch": (policy(f"torch.isfinite = print  # <-\n{R}"),
                    "may only be assigned or deleted as `self.<name>`"),
    "patch functional": (policy(f"nn.functional.relu = F.gelu  # <-\n{R}"),
                         "may only be assigned or deleted"),
    "patch math": (policy(f"math.pi += 1  # <-\n{R}"), "may only be assigned or deleted"),
    "nested self store": (policy(f"self.fc.weight = None  # <-\n{R}"),
                          "may only be assigned or deleted"),
    "store on a tensor": (policy(f"x = tiles\nx.y = 1  # <-\n{R}"),
                          "may only be assigned or deleted"),
    "augmented nested store": (policy(f"self.fc.bias += 1  # <-\n{R}"),
                               "may only be assigned or deleted"),
    "requires_grad store": (policy(R, init="self.w.requires_grad = False  # <-"),
                            "may only be assigned or deleted"),
    "data store": (policy(R, init="self.w.data = torch.zeros(())  # <-"),
                   "may only be assigned or deleted"),
    "delete an attribute": (policy(f"del tiles.grad  # <-\n{R}"),
                            "may only be assigned or deleted"),
    "loop target attribute": (policy(f"for tiles.x in [1]:  # <-\n    pass\n{R}"),
                              "may only be assigned or deleted"),
    "shadow a module method": (policy(R, init="self.float = nn.Parameter(torch.ones(1))  # <-"),
                               "`float` is one of nn.Module's own names"),
    "overwrite training": (policy(R, init="self.training = 1  # <-"), "`training` is one of"),
    "override parameters": (policy(R, extra='''
        def parameters(self):  # <-
            return []
    '''), "`parameters` is one of nn.Module's own names"),
    "register an internal": (policy(R, init="self.register_buffer('_modules', None)  # <-"),
                             "`_modules` is one of"),
    "register a computed name": (policy(R, init="self.register_buffer('a' + 'b', None)  # <-"),
                                 "must be a plain string"),
    # 5. what stays refused
    "with open": (policy(f"with open('/etc/passwd') as f:  # <-\n    pass\n{R}"),
                  "`with` may only be used as"),
    "with a tensor": (policy(f"with tiles:  # <-\n    pass\n{R}"), "`with` may only be used"),
    "super elsewhere": (policy("return super().forward(tiles)  # <-"),
                        "`super()` may only be used"),
    "super kept": (policy(f"s = super()  # <-\n{R}"), "`super()` may only be used"),
    "super with other arguments": (policy(R, init="super(nn.Module, self).__init__()  # <-"),
                                   "`super()` may only be used"),
    "rebind torch": (policy(f"torch = tiles  # <-\n{R}"), "`torch` is an imported name"),
    "module as parameter": (policy(R, extra='''
        def helper(self, math):  # <-
            return math
    '''), "`math` is an imported name"),
    "loop over F": (policy(f"for F in [tiles]:  # <-\n    pass\n{R}"), "`F` is an imported"),
    "rebind super": (policy(f"super = print  # <-\n{R}"), "`super` is the name of a Python"),
    "rebind a built-in": (policy(f"input = tiles  # <-\n{R}"), "`input` is the name of a Python"),
    "rebind staticmethod": ("staticmethod = 1  # <-\n" + policy(R),
                            "`staticmethod` is the name of a Python"),
    "rebind the class": (policy(f"RacecarPolicy = tiles  # <-\n{R}"),
                         "`RacecarPolicy` is a class of the code"),
    "import twice under one name": ("import torch.nn.functional as F\n"
                                    "import math as F  # <-\n" + policy(R),
                                    "`F` is already imported"),
    "nested class": (policy(f"class Inner(nn.Module):  # <-\n    pass\n{R}"),
                     "defined inside another definition"),
    "class decorator": (HEADER + "@staticmethod  # <-\nclass RacecarPolicy(nn.Module):\n"
                        "    def forward(self, tiles, indicators):\n        return tiles\n",
                        "may not have a decorator"),
    "nested decorator": (policy(f"@staticmethod  # <-\ndef inner(x):\n    return x\n{R}"),
                         "decorator"),
    "except star": (policy(f"try:  # <-\n    pass\nexcept* ValueError:\n    pass\n{R}"),
                    "`except*`"),
    "async comprehension": (policy(f"x = [y async for y in tiles]  # <-\n{R}"),
                            "asynchronous"),
    "lambda": (policy(f"f = lambda: 1  # <-\n{R}"), "lambdas"),
    "nonlocal": (policy(f"def inner():\n    nonlocal tiles  # <-\n{R}"), "`nonlocal`"),
    "getattr": (policy("return getattr(tiles, 'numpy')()  # <-"), "`getattr`"),
    "vars": (policy("return vars(self)  # <-"), "`vars`"),
    "an unknown built-in": (policy("return str(tiles)  # <-"), "`str` is neither defined"),
    "forward static": (HEADER + "class RacecarPolicy(nn.Module):\n    @staticmethod\n"
                       "    def forward(tiles, indicators, x):  # <-\n        return tiles\n",
                       "`forward` must be a plain method"),
    "method without self": (policy(R, extra='''
        def helper():  # <-
            return 1
    '''), "must be `self`"),
}


def marked_line(code: str) -> int:
    return next(n for n, text in enumerate(code.splitlines(), 1) if text.endswith("# <-"))


@pytest.mark.parametrize("name", list(HOLES))
def test_holes_are_refused_with_one_sentence_naming_the_line(name: str) -> None:
    code, expected = HOLES[name]
    with pytest.raises(CodeRejected) as caught:
        validate_code(code)
    message = str(caught.value)
    line = marked_line(code)
    assert expected in message
    assert caught.value.line == line and message.startswith(f"Line {line}: "), message
    assert "\n" not in message and message.endswith(".")
    assert not re.search(r"[.;:]\s+[A-Z]", message.removeprefix(f"Line {line}: ")), message


@pytest.mark.parametrize("forward", [
    "with torch.no_grad():\n    x = tiles * 1.0\nreturn x[:, 0, :3]",
    "with torch.enable_grad():\n    pass\nwith torch.inference_mode():\n    pass\n" + R,
    "out = torch.zeros(tiles.shape[0], 3)\nout[:, 0] = tiles[:, 0, 0]\nout[:, 1:] += 0.5\n"
    "return out",
    "self.count = 1\nself.count += 1\ndel self.count\n" + R,
    "return RacecarPolicy.scale(tiles)[:, 0, :3]",
    "x, *rest = tiles.unbind(dim=1)\nreturn torch.stack([x[:, 0]] * 3, dim=1)",
    "best = torch.max(tiles[:, :, 6], dim=1)\nreturn torch.stack([best.values, "
    "best.indices.float(), tiles.shape[1] * self.w + 0 * best.values], dim=1)",
    "parts = {k: v for k, v in zip('abc', tiles.unbind(dim=2))}\n"
    "return torch.stack([parts['a'][:, 0], parts['b'][:, 0], parts['c'][:, 0]], dim=1)",
])
def test_allowed_neighbours_of_the_holes_pass(forward: str) -> None:
    validate_code(policy(forward, extra='''
        @staticmethod
        def scale(tensor):
            return tensor * 2.0
    '''))


# --- the lists hold on the installed torch ----------------------------------------------------


def resolve(path: str) -> Any:
    module, _, name = path.rpartition(".")
    return getattr(importlib.import_module(module), name)


def test_every_allowed_path_is_a_real_non_module_name() -> None:
    missing, modules = [], []
    for path in sorted(ALLOWED_PATHS):
        try:
            value = resolve(path)
        except (AttributeError, ImportError):
            missing.append(path)
            continue
        if isinstance(value, types.ModuleType):
            modules.append(path)
    assert not missing, f"not in the installed torch / math: {missing}"
    assert not modules, f"modules in ALLOWED_PATHS: {modules}"


def test_prefix_modules_are_modules() -> None:
    for path in PREFIX_MODULES:
        assert isinstance(importlib.import_module(path), types.ModuleType)


def test_module_own_names_cover_the_installed_nn_module() -> None:
    module = nn.Module()
    own = {name for name in {*dir(module), *vars(module)} if not name.startswith("__")}
    assert own <= validation._MODULE_OWN, sorted(own - validation._MODULE_OWN)


DANGEROUS = ("os", "posix", "nt", "sys", "builtins", "importlib", "ctypes", "_ctypes", "io",
             "_io", "subprocess", "shutil", "pickle", "socket", "inspect", "gc", "types")


def reachable_objects() -> dict[str, Any]:
    """What structure code can hold in a variable, one of each kind, and every allowed name."""
    x = torch.rand(4, 3)
    linear = nn.Linear(3, 2)
    objects: dict[str, Any] = {
        "torch": torch, "torch.nn": nn, "torch.nn.functional": F, "torch.nn.init": nn.init,
        "math": math, "torch.special": torch.special, "torch.linalg": torch.linalg,
        "tensor": x, "scalar tensor": torch.tensor(1.0), "int tensor": torch.arange(3),
        "parameter": nn.Parameter(torch.zeros(2)), "module": nn.Module(), "linear": linear,
        "sequential": nn.Sequential(linear), "module list": nn.ModuleList([linear]),
        "module dict": nn.ModuleDict({"a": linear}),
        "parameter list": nn.ParameterList([nn.Parameter(torch.zeros(1))]),
        "parameter dict": nn.ParameterDict({"a": nn.Parameter(torch.zeros(1))}),
        "max result": torch.max(x, dim=0), "size": x.shape, "dtype": x.dtype,
        "device": x.device, "finfo": torch.finfo(torch.float32), "no_grad": torch.no_grad(),
        "generator": torch.Generator(),
        "parameters()": linear.parameters(), "chunk": x.chunk(2), "list": [1], "dict": {"a": 1},
        "tuple": (1,), "str": "s", "int": 1, "float": 1.0, "bool": True, "range": range(2),
        "generator expression": (i for i in ()), "exception": ValueError("x"), "None": None,
    }
    for path in ALLOWED_PATHS:
        objects[path] = resolve(path)
    return objects


def dangerous(value: Any) -> bool:
    if isinstance(value, types.ModuleType):
        return True
    if value in (type, object, getattr, setattr, eval, exec, open, __import__):
        return True
    module = getattr(value, "__module__", None) if callable(value) else None
    return isinstance(module, str) and module.split(".")[0] in DANGEROUS and not (
        isinstance(value, type) and module == "builtins" and value not in (type, object))


def allowed_values(obj: Any) -> Iterator[tuple[str, Any]]:
    for name in sorted(ALLOWED_ATTRIBUTES):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                yield name, getattr(obj, name)
            except Exception:  # noqa: BLE001 - a missing or failing attribute reaches nothing
                continue


def test_no_allowed_attribute_reaches_a_module_or_the_system() -> None:
    """Two steps deep from every reachable object, no allowed attribute name yields a module or
    a function of os / sys / builtins / importlib / ctypes."""
    found = []
    frontier = list(reachable_objects().items())
    for _depth in range(2):
        following = []
        for label, obj in frontier:
            for name, value in allowed_values(obj):
                if dangerous(value):
                    found.append(f"{label}.{name} -> {value!r}")
                elif not callable(value) and not isinstance(value, int | float | str | bool):
                    following.append((f"{label}.{name}", value))
        frontier = following
    assert not found, found


def test_allowed_attributes_hold_no_private_or_reflective_names() -> None:
    assert not [name for name in ALLOWED_ATTRIBUTES if name.startswith("_")]
    refused = {"type", "apply", "format", "format_map", "numpy", "storage", "untyped_storage",
               "grad_fn", "register_hook", "load_state_dict", "state_dict", "tofile", "data_ptr",
               "share_memory_", "set_", "backward", "mro", "functional", "nn", "modules_to_load"}
    assert not refused & ALLOWED_ATTRIBUTES
