"""Built-in cases: the case files shipped beside this module. Each documents its sources."""

from __future__ import annotations

import tomllib
from pathlib import Path

from mpsval.cases import Case

CASE_DIRECTORY = Path(__file__).resolve().parent


def builtin_names() -> list[str]:
    return sorted(path.stem for path in CASE_DIRECTORY.glob("*.toml"))


def builtin_case(name: str) -> Case:
    """The built-in case of that name (KeyError naming the known ones otherwise)."""
    from mpsval.cases.schema import load_case

    path = CASE_DIRECTORY / f"{name}.toml"
    if not path.is_file():
        raise KeyError(f"no built-in case {name!r}; built-in cases: {', '.join(builtin_names())}")
    return load_case(path)


def descriptions() -> dict[str, str]:
    return {name: tomllib.loads((CASE_DIRECTORY / f"{name}.toml").read_text())["description"] for name in builtin_names()}
