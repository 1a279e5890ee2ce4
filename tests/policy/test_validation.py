"""validate_code: the allow-list accepts ordinary policies and refuses everything else clearly."""

from __future__ import annotations

import textwrap

import pytest

from interpretrt.policy.errors import CodeRejected
from interpretrt.policy.validation import FEATURES_CLASS, validate_code
from tests.policy.sample_code import FEATURES, LANE_KEEPER, STALLS_IN_HAIRPINS, UNBATCHED

HEADER = "import torch\nfrom torch import nn\n\n"


def policy(body: str, header: str = HEADER) -> str:
    """A RacecarPolicy whose forward body is `body` (indented for you)."""
    return header + (
        "class RacecarPolicy(nn.Module):\n"
        "    def __init__(self):\n"
        "        super().__init__()\n"
        "        self.w = nn.Parameter(torch.tensor(0.1))\n\n"
        "    def forward(self, tiles, indicators):\n"
        + textwrap.indent(textwrap.dedent(body).strip("\n"), "        ") + "\n"
    )


@pytest.mark.parametrize("code", [LANE_KEEPER, UNBATCHED, STALLS_IN_HAIRPINS], ids=[
    "batched", "paper-style-unbatched", "functional"])
def test_good_policies_pass(code: str) -> None:
    validate_code(code)


def test_feature_layer_passes_with_its_class_name() -> None:
    validate_code(FEATURES, class_name=FEATURES_CLASS)
    with pytest.raises(CodeRejected, match="RacecarPolicy"):
        validate_code(FEATURES)


@pytest.mark.parametrize("header", [
    "import torch\nimport torch.nn as nn\n",
    "import torch\nfrom torch import nn\nimport torch.nn.functional as F\nimport math\n",
    "from __future__ import annotations\nimport torch\nfrom torch import nn\n",
    "import torch\nfrom torch import nn\nfrom torch.nn import functional as F\n",
    "import torch\nimport torch.nn\nnn = torch.nn\n",
])
def test_allowed_import_forms(header: str) -> None:
    code = policy("return torch.stack([tiles[:, 0, 0] * self.w] * 3, dim=1)", header=header)
    if "nn = torch.nn" in header:
        with pytest.raises(CodeRejected, match="`torch.nn` is a module"):
            validate_code(code)
    else:
        validate_code(code)


def test_constants_helpers_comprehensions_and_own_names_pass() -> None:
    code = HEADER + textwrap.dedent('''
        """Module docstring."""
        HALF_WIDTH = 0.2
        LIMITS = (-1.0, 1.0)


        class RacecarPolicy(nn.Module):
            """Docstring."""

            def __init__(self):
                super().__init__()
                self.w = nn.Parameter(torch.tensor(0.1))
                self.version = nn.Parameter(torch.tensor(0.0))

            def _mean_x(self, tiles, n):
                return tiles[:, :n, 0].mean(dim=1)

            def forward(self, tiles, indicators):
                inputs = self._mean_x(tiles, 3)
                parts = [inputs * self.w for _ in range(3)]
                steer = torch.clamp(parts[0], LIMITS[0], LIMITS[1]) / HALF_WIDTH
                return torch.stack([steer, parts[1], parts[2]], dim=1)
    ''')
    validate_code(code)


REFUSED = {
    "import os": ("import os\n" + policy("return tiles"), "imports `os`"),
    "import subprocess": ("import subprocess\n" + policy("return tiles"), "imports `subprocess`"),
    "from os import system": ("from os import system\n" + policy("return tiles"), "`os`"),
    "import inside": (policy("import os\nreturn tiles"), "top of the module"),
    "relative import": ("from . import x\n" + policy("return tiles"), "imports"),
    "from torch import save": ("from torch import save\n" + policy("return tiles"),
                               "`save` from `torch`"),
    "star import": ("from torch.nn.functional import *\n" + policy("return tiles"), "one by one"),
    "subclasses": (policy("return ().__class__.__bases__[0].__subclasses__()"), "__class__"),
    "dunder name": (policy("return __builtins__"), "__builtins__"),
    "getattr game": (policy("return getattr(tiles, '__cla' + 'ss__')"), "`getattr`"),
    "open": (policy("open('/tmp/x', 'w').write('x')\nreturn tiles"), "`open`"),
    "eval": (policy("return eval('1')"), "`eval`"),
    "exec": (policy("exec('x = 1')\nreturn tiles"), "`exec`"),
    "exit": (policy("exit()\nreturn tiles"), "`exit`"),
    "breakpoint": (policy("breakpoint()\nreturn tiles"), "`breakpoint`"),
    "type()": (policy("return type(tiles)"), "`type`"),
    "vars": (policy("return vars(self)"), "`vars`"),
    "globals": (policy("return globals()"), "`globals`"),
    "torch.save": (policy("torch.save(tiles, '/tmp/x.pt')\nreturn tiles"), "`torch.save`"),
    "torch.load": (policy("return torch.load('/tmp/x.pt')"), "`torch.load`"),
    "torch.from_file": (policy("return torch.from_file('/etc/passwd')"), "`torch.from_file`"),
    "torch.hub": (policy("return torch.hub.load('a', 'b')"), "`torch.hub`"),
    "torch.ops": (policy("return torch.ops.aten.add(tiles, 1)"), "`torch.ops`"),
    "torch._C": (policy("return torch._C._get_tracing_state()"), "`torch._C`"),
    "torch.jit": (policy("return torch.jit.script(self)"), "`torch.jit`"),
    "torch.compile": (policy("return torch.compile(self)"), "`torch.compile`"),
    "torch.utils": (policy("return torch.utils.cpp_extension"), "`torch.utils`"),
    "torch.library": (policy("return torch.library.Library('x', 'DEF')"), "`torch.library`"),
    "torch.cuda": (policy("return torch.cuda.is_available()"), "`torch.cuda`"),
    "torch.classes": (policy("return torch.classes.load_library('x.so')"), "`torch.classes`"),
    "torch.os": (policy("return torch.os.system('ls')"), "`torch.os`"),
    "tensor.numpy().tofile": (policy("tiles.numpy().tofile('/tmp/x')\nreturn tiles"),
                              "`numpy`"),
    "str.format": (policy("return '{0.__class__}'.format(tiles)"), "`format`"),
    "lambda": (policy("f = lambda t: t\nreturn f(tiles)"), "lambdas"),
    "global": (policy("global X\nreturn tiles"), "`global`"),
    "yield": (policy("yield tiles"), "generators"),
    "top-level call": (HEADER + "print('hi')\n" + policy("return tiles", header=""),
                       "top level"),
    "top-level tensor": (HEADER + "W = torch.ones(3)\n" + policy("return tiles", header=""),
                         "plain constants"),
    "top-level function": (HEADER + "def f():\n    pass\n" + policy("return tiles", header=""),
                           "outside the class"),
    "decorator": (policy("return tiles").replace("    def forward",
                                                 "    @property\n    def forward"),
                  "decorator"),
    "metaclass": (HEADER + "class RacecarPolicy(nn.Module, metaclass=X):\n    pass\n",
                  "metaclass"),
    "not a module": (HEADER + "class RacecarPolicy:\n    def forward(self, t, i):\n"
                     "        return t\n", "subclass `nn.Module`"),
    "wrong class name": (LANE_KEEPER.replace("RacecarPolicy", "CarPolicy"),
                         "named `RacecarPolicy"),
    "forward signature": (policy("return tiles").replace("tiles, indicators):",
                                                         "obs):"), "exactly"),
    "no forward": (HEADER + "class RacecarPolicy(nn.Module):\n    pass\n", "no `forward"),
    "undefined name": (policy("return os_module.system('x')"), "`os_module`"),
    "private attribute": (policy("return tiles._base"), "`_base`"),
    "dunder method": (policy("return tiles").replace("def __init__", "def __getattr__"),
                      "`__getattr__`"),
    "init through class": (policy("nn.Module.__init__(self)\nreturn tiles"),
                           "super().__init__()"),
    "syntax error": (policy("return (tiles"), "not valid Python"),
    "empty": ("   \n", "empty"),
    "async": (policy("return tiles").replace("def forward", "async def forward"),
              "asynchronous"),
}


@pytest.mark.parametrize("name", list(REFUSED))
def test_refused_with_one_readable_sentence(name: str) -> None:
    code, expected = REFUSED[name]
    with pytest.raises(CodeRejected) as caught:
        validate_code(code)
    message = str(caught.value)
    assert expected in message
    assert "\n" not in message and message.endswith(".")


def test_message_names_the_line() -> None:
    code = policy("x = tiles\ntorch.save(x, 'f')\nreturn x")
    with pytest.raises(CodeRejected) as caught:
        validate_code(code)
    line = code.splitlines().index("        torch.save(x, 'f')") + 1
    assert caught.value.line == line
    assert str(caught.value).startswith(f"Line {line}:")


def test_huge_and_deeply_nested_code_is_refused_without_harm() -> None:
    with pytest.raises(CodeRejected, match="characters"):
        validate_code("x = 1\n" * 20_000)
    with pytest.raises(CodeRejected):
        validate_code("x = " + "-" * 50_000 + "1\n")
