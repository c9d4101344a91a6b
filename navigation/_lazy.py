"""Package faces that import their modules on first use (PEP 562), so that importing a package
costs nothing until a name is used: ``mailbot --help`` must not import OpenCV or SciPy.

    __getattr__, __dir__ = attach(__name__, {"Mission": "navigation.mission.runner"})
"""

import importlib
from collections.abc import Callable, Mapping

__all__ = ["attach"]


def attach(
    package: str, names: Mapping[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """Module ``__getattr__`` and ``__dir__`` for ``package`` that import ``names[name]`` on
    first access of ``name`` and return its attribute of that name."""

    def getattr_(name: str) -> object:
        try:
            module = names[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        return getattr(importlib.import_module(module), name)

    def dir_() -> list[str]:
        return sorted(names)

    return getattr_, dir_
