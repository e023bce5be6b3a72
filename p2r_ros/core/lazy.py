"""Package attributes that import their module on first use (PEP 562).

A package that mixes light modules with ones that pull in torch or rclpy exports its public names
this way, so that `import p2r_ros.training.data` (which the generator needs) does not load the
trainer, and `p2r generate` or `p2r to-bag` never import torch.
"""

import importlib
from collections.abc import Callable, Mapping


def lazy_attributes(package: str, modules: Mapping[str, str]) -> Callable[[str], object]:
    """A module `__getattr__` that finds each name in `modules` (name -> submodule of `package`)."""
    def attribute(name: str) -> object:
        if name in modules:
            return getattr(importlib.import_module(f'{package}.{modules[name]}'), name)
        raise AttributeError(f'module {package!r} has no attribute {name!r}')

    return attribute
