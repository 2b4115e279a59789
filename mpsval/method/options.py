"""Method options, one per concern, and the named presets.

Code branches on the options, never on a preset name. The fields of :class:`MethodOptions` are the
settings that the stages declare (:mod:`mpsval.method.stages`): each with its default, a one-line
description and its allowed values as field metadata (``dataclasses.fields(MethodOptions)``). An
invalid value or combination is refused when the object is built, with a message that names the
field and what it allows. docs/methods.md gives each option's source and findings.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from mpsval.cases import Case
from mpsval.kernels import compiled as fk
from mpsval.method.lattice import ReferenceLattice
from mpsval.method.neighbours import NeighbourCache
from mpsval.method.settings import OptionError, Setting
from mpsval.method.stages import CONCERNS
from mpsval.method.stages.base import declared_settings
from mpsval.method.stages.pressure_solve import PressureSolve

__all__ = ["CHOICES", "PRESETS", "SETTINGS", "MethodOptions", "OptionError", "method_options", "resolve"]

#: every setting of the method, by field name, in the order of the fields
SETTINGS: dict[str, Setting] = {
    setting.name: setting
    for owner in (ReferenceLattice, *CONCERNS.values(), PressureSolve, NeighbourCache)
    for setting in declared_settings(owner)
}
#: the allowed values of each option that picks a variant or a solver
CHOICES: dict[str, tuple] = {name: s.choices for name, s in SETTINGS.items() if s.choices is not None}

# The CMPS presets use the corrected forms where the printed ones fail the V&V (docs/methods.md,
# "Findings against the paper"); the printed forms stay available as option values.
PRESETS: dict[str, dict[str, object]] = {
    "mps": {"gradient": "standard", "viscosity": "laplacian", "ppe_source": "density"},
    "cmps": {"gradient": "cmps-corrected", "viscosity": "laplacian", "ppe_source": "density"},
    "cmps-sbv": {"gradient": "cmps-corrected", "viscosity": "sbv-normalised", "ppe_source": "density"},
    "cmps-hs": {"gradient": "cmps-corrected", "viscosity": "laplacian", "ppe_source": "hs-normalised",
                "density_error_weight": 0.2},
    # cmps-hs with the lattice-normalised higher-order Laplacian (hl), weak compressibility (wc), the
    # particle-distribution free surface (asym), virtual surface particles (vp), Lind shifting
    # (shift), and no collision model; Ma = 0.07672 is the 1e-6 1/Pa it had in 1/Pa on the Lobovsky
    # dam break (docs/methods.md, compressibility_mach)
    "cmps-hs-hl-wc-asym-vp-shift": {
        "gradient": "cmps-corrected", "viscosity": "laplacian", "ppe_source": "hs-normalised",
        "laplacian": "hl-normalised", "density_error_weight": 0.1, "compressibility_mach": 0.07672,
        "free_surface": "number-density-and-asymmetry", "free_surface_stabilisation": "virtual-particles",
        "shifting": "lind", "collision": False},
}


class _Options:
    """The behaviour of MethodOptions; its fields are made from SETTINGS below."""

    def __post_init__(self):
        for setting in SETTINGS.values():
            setting.check(getattr(self, setting.name))
        for concern in CONCERNS.values():
            concern.selected(self).validate(self)

    @property
    def re_max_over_l0(self) -> float:
        return max(self.re_n_over_l0, self.re_lap_over_l0)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def preset_name(self) -> str | None:
        """The preset these options match in every setting the preset fixes, if any; of several
        (cmps-hs-hl-wc-asym-vp-shift fixes everything cmps-hs does and more), the one fixing most."""
        matches = [(len(choice), name) for name, choice in PRESETS.items()
                   if all(getattr(self, key) == value for key, value in choice.items())]
        return max(matches)[1] if matches else None


MethodOptions = dataclasses.make_dataclass(
    "MethodOptions",
    [(s.name, s.annotation, dataclasses.field(default=s.default, metadata=s.metadata())) for s in SETTINGS.values()],
    bases=(_Options,), frozen=True)
MethodOptions.__module__ = __name__
MethodOptions.__doc__ = ("Everything that selects and tunes the method: one field per setting of the stages, its "
                         "description and allowed values in the field's metadata (docs/methods.md: sources and "
                         "findings).")


def method_options(method: str | MethodOptions = "cmps-hs", overrides: Mapping[str, Any] | None = None) -> MethodOptions:
    """Options from a preset name (or existing options) with per-field overrides."""
    if isinstance(method, MethodOptions):
        base = method
    else:
        if method not in PRESETS:
            raise OptionError(f"method = {method!r} is not a preset; choose one of {', '.join(PRESETS)}")
        base = MethodOptions(**PRESETS[method])
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - set(SETTINGS))
    if unknown:
        raise OptionError(f"unknown option(s) {', '.join(unknown)}; allowed: {', '.join(SETTINGS)}")
    return dataclasses.replace(base, **overrides)


def resolve(case: Case, method: str | MethodOptions | None, dx: float | None, t_end: float | None,
            options: dict | None) -> tuple[MethodOptions, float, float]:
    """Options, dx and t_end of a run: the call's values over the case's own.

    A preset name (or None: the case's method) takes the case's ``[options]`` and then
    ``options`` over it; a MethodOptions object is used as given, with ``options`` over it.
    Errors are OptionError naming the field."""
    if isinstance(method, MethodOptions):
        opts = method_options(method, options)
    else:
        preset = method_options(case.method if method is None else method)
        try:
            opts = method_options(preset, {**case.options, **(options or {})})
        except OptionError as error:
            raise OptionError(f"options: {error}") from None
    dx = case.dx if dx is None else fk.positive("dx", dx)
    t_end = case.t_end if t_end is None else fk.positive("t_end", t_end)
    return opts, dx, t_end
