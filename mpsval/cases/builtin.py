"""Built-in cases: the case files shipped beside this module. Each documents its sources.

A built-in case is either a single file ``<name>.toml`` or, for a validation case, a folder
``<name>/`` holding ``<name>.toml`` and a README (data sources, assumptions, resolutions).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from mpsval.cases import Case

CASE_DIRECTORY = Path(__file__).resolve().parent


def _paths() -> dict[str, Path]:
    found = {path.stem: path for path in CASE_DIRECTORY.glob("*.toml")}
    for path in CASE_DIRECTORY.glob("*/*.toml"):
        if path.stem == path.parent.name:
            if path.stem in found:
                raise RuntimeError(f"built-in case {path.stem!r} is both {found[path.stem]} and {path}")
            found[path.stem] = path
    return found


def builtin_names() -> list[str]:
    return sorted(_paths())


def builtin_path(name: str) -> Path:
    """The case file of a built-in case (KeyError naming the known ones otherwise)."""
    paths = _paths()
    if name not in paths:
        raise KeyError(f"no built-in case {name!r}; built-in cases: {', '.join(sorted(paths))}")
    return paths[name]


def builtin_folder(name: str) -> Path | None:
    """The folder of a validation case (with its README), None for a single-file case."""
    path = builtin_path(name)
    return path.parent if path.parent != CASE_DIRECTORY else None


def builtin_case(name: str) -> Case:
    """The built-in case of that name (KeyError naming the known ones otherwise)."""
    from mpsval.cases.schema import load_case

    return load_case(builtin_path(name))


def descriptions() -> dict[str, str]:
    return {name: tomllib.loads(path.read_text())["description"] for name, path in sorted(_paths().items())}
