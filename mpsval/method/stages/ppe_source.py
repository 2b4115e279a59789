"""The source term of the PPE: the density-invariance source of Eq. 10 or the higher-order source of
Eqs. 24-26, the error-compensating source added to the latter, and the weak compressibility.

With compressibility alpha the PPE becomes lap p - rho alpha/dt^2 p = source (n/n0 - 1 = alpha p),
which also keeps a fully confined fluid solvable. alpha is given either in 1/Pa (compressibility) or
as a Mach number Ma against the case's velocity scale U (compressibility_mach): alpha = 1/(rho c^2)
with the sound speed c = U/Ma, so that a case scaled in length (Froude scaling) keeps its Mach number
and its dimensionless answer.
"""

from __future__ import annotations

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.method.settings import OptionError, Setting
from mpsval.method.stages.base import Concern

#: the isothermal compressibility of water near 20 C, 1/Pa (bulk modulus 2.2 GPa): a physical
#: constant, which keeps its unit
WATER_COMPRESSIBILITY = 0.45e-9
#: the largest compressibility_mach: the density varies by about Ma^2/2 (isentropic), 4.5 % at 0.3,
#: the usual limit of flow treated as incompressible
MAX_MACH = 0.3


class PPESource(Concern):
    """The PPE source."""

    option = "ppe_source"
    default = "density"
    doc = "the PPE source: Eq. 10 or a form of the higher-order source of Eq. 26"
    settings = (Setting("compressibility", WATER_COMPRESSIBILITY,
                        "alpha in lap p - rho alpha/dt^2 p = source, 1/Pa (water: 0.45e-9); up to 1e-5, a sound speed "
                        "of 10 m/s; used while compressibility_mach is 0", 0.0, 1e-5),
                Setting("compressibility_mach", 0.0,
                        "Ma = U/c of the weak compressibility, alpha = Ma^2/(rho U^2) with U the case's velocity "
                        "scale (free-fall speed sqrt(2 |g| H), the fastest initial particle or a wall's peak speed); replaces "
                        "compressibility, 0 is off; up to 0.3, where the density varies by Ma^2/2 = 4.5 %",
                        0.0, MAX_MACH),
                Setting("compressibility_form", "absolute",
                        "what alpha relates the density to: the pressure (absolute: n/n0 - 1 = alpha p) or its change over "
                        "the step (rate: alpha (p - p_k), the first step incompressible: no pressure history)",
                        choices=("absolute", "rate")),)

    #: the weight of the Eq. 10 density-error term in the source, which the virtual surface
    #: particles complete (SurfaceStabilisation.add_virtual_source)
    density_error_weight: float

    def __init__(self, options, lattice, fluid):
        super().__init__(options, lattice, fluid)
        self.compressibility = self.alpha(options, fluid)

    @staticmethod
    def alpha(options, fluid) -> float:
        """alpha in 1/Pa: Ma^2/(rho U^2) with compressibility_mach, else the compressibility option."""
        mach = options.compressibility_mach
        if mach == 0.0:
            return options.compressibility
        if fluid.velocity_scale <= 0.0:
            raise OptionError(f"compressibility_mach = {mach} needs the case's velocity scale, and this case has "
                              "none (no gravity, the fluid at rest at t = 0 and no moving wall); set compressibility in "
                              "1/Pa instead (with compressibility_mach = 0)")
        return mach**2 / (fluid.rho * fluid.velocity_scale**2)

    @classmethod
    def validate(cls, options):
        if options.compressibility_mach != 0.0 and options.compressibility != WATER_COMPRESSIBILITY:
            raise OptionError(f"compressibility = {options.compressibility} and compressibility_mach = "
                              f"{options.compressibility_mach} both set the weak compressibility; set one: "
                              f"compressibility_mach with compressibility at its default {WATER_COMPRESSIBILITY}, "
                              "or compressibility with compressibility_mach = 0")

    def source(self, pos, vel, nbrs: fk.Neighbours, number_density: np.ndarray, role: np.ndarray,
               dt: float) -> np.ndarray:
        """The source of every particle at the predicted state (Eq. 10 or Eq. 26 with its density-error
        term), ``role`` the free-surface criterion's roles."""
        raise NotImplementedError

    def virtual_density_gain(self, number_density: np.ndarray, virtual: np.ndarray, dt: float) -> np.ndarray:
        """What the density-error term gains where ``virtual`` (the virtual particles' V_i) completes
        ``number_density``: its weight times rho/dt^2 (-V_i/n0), the term being linear in n."""
        return -self.density_error_weight * self.fluid.rho / dt**2 * virtual / self.lattice.n0_n

    def compressibility_shift(self, dt: float, first_step: bool) -> float:
        """rho alpha / dt^2, the shift of the PPE's diagonal (0 in the first step of the rate form)."""
        if first_step and self.options.compressibility_form == "rate":
            return 0.0
        return self.fluid.rho * self.compressibility / dt**2

    def compressibility_reference(self, pressure_before: np.ndarray, of_zero: np.ndarray) -> np.ndarray:
        """The unknown that the compressibility term measures the pressure from: that of p = 0
        (absolute), or of the pressure before the step (rate)."""
        if self.options.compressibility_form == "rate":
            return of_zero + pressure_before
        return of_zero


class DensitySource(PPESource, value="density"):
    """Eq. 10, relaxed: gamma rho/dt^2 (n0 - n*)/n0."""

    settings = (Setting("density_relaxation", 0.2,
                        "gamma of Eq. 10 (1 in the paper): the lattice-sum gain of the operators (up to 1.4) makes "
                        "gamma = 1 oscillate; 0.2 is the usual MPS relaxation", 0.01, 1.0),)

    @property
    def density_error_weight(self) -> float:
        return self.options.density_relaxation

    @classmethod
    def validate(cls, options):
        super().validate(options)
        if options.density_error_weight != 0.0:
            raise OptionError("density_error_weight adds the Eq. 10 density error to a higher-order source; "
                              "with ppe_source = 'density' it must be 0 (use density_relaxation instead)")

    def source(self, pos, vel, nbrs, number_density, role, dt):
        lattice = self.lattice
        return self.options.density_relaxation * fk.ppe_source_density(number_density, lattice.n0_n, self.fluid.rho, dt)


class HigherOrderSource(PPESource):
    """s rho/(n0 dt) Dn/Dt (Eqs. 24-26) plus a weighted Eq. 10 density-error term.

    Eq. 10 follows from Eq. 23 with the correction-step rate (n0 - n*)/dt, which is minus the rate
    that the predicted velocity u* imposes (n* - n_k = dt Dn/Dt|u*, n_k = n0). Eq. 26 substitutes the
    u* rate of Eqs. 24-25 for it unchanged, which reverses the sign: a compressed region
    (Dn/Dt > 0) then gets negative pressure. The sign s is +1 as printed, -1 consistent with Eq. 10."""

    settings = (Setting("density_error_weight", 0.0,
                        "weight of an Eq. 10 density-error term added to the higher-order source (0: Eq. 26 alone)",
                        0.0, 1.0),
                Setting("density_error_support", "all",
                        "where the density-error term acts: every particle, or the interior, whose support the free "
                        "surface does not truncate (neither a free-surface particle nor an unknown with one within "
                        "re_n): there n0 - n* is a density error and not a missing neighbourhood",
                        choices=("all", "interior")),
                Setting("density_error_side", "both",
                        "which density errors the term corrects: both (Eq. 10) or compression alone (n* > n0; a "
                        "spread-out region gets no suction)", choices=("both", "compression")),)
    #: s in s rho/(n0 dt) Dn/Dt
    sign: float

    @property
    def density_error_weight(self) -> float:
        return self.options.density_error_weight

    def density_error(self, number_density: np.ndarray, dt: float) -> np.ndarray:
        """The density-error term before its weight: Eq. 10, or its compression side."""
        kernel = fk.compression_source_density if self.options.density_error_side == "compression" else \
            fk.ppe_source_density
        return kernel(number_density, self.lattice.n0_n, self.fluid.rho, dt)

    def virtual_density_gain(self, number_density, virtual, dt):
        """With the compression side alone the term is not linear in n: the gain is the term's change
        when the virtual particles complete n."""
        if self.options.density_error_side == "both":
            return super().virtual_density_gain(number_density, virtual, dt)
        return self.density_error_weight * (self.density_error(number_density + virtual, dt)
                                            - self.density_error(number_density, dt))

    def rate(self, pos, vel, nbrs: fk.Neighbours) -> np.ndarray:
        """Dn/Dt of Eq. 25 within re_n."""
        return fk.number_density_rate(pos, vel, nbrs, self.lattice.re_n)

    def higher_order(self, pos, vel, nbrs, dt) -> np.ndarray:
        lattice = self.lattice
        return self.sign * fk.ppe_source_hs(pos, vel, nbrs, lattice.re_n, lattice.n0_n, self.fluid.rho, dt)

    def source(self, pos, vel, nbrs, number_density, role, dt):
        higher_order = self.higher_order(pos, vel, nbrs, dt)
        weight = self.options.density_error_weight
        if weight == 0.0:
            return higher_order
        density_error = self.density_error(number_density, dt)
        if self.options.density_error_support == "interior":
            # a free-surface particle's support and its first interior layer's are cut by the void:
            # on a still lattice the layer below a flat surface has n* = 0.992 n0 at re = 2.1 l0
            density_error[fk.space_potential_receivers(pos, role, nbrs, self.lattice.re_n) != 0] = 0.0
        return higher_order + weight * density_error


class PrintedHigherOrderSource(HigherOrderSource, value="hs"):
    """Eq. 26 as printed: rho/(n0 dt) Dn/Dt."""

    sign = 1.0


class CorrectedHigherOrderSource(HigherOrderSource, value="hs-corrected"):
    """Eq. 26 with the sign that makes it the linearisation of Eq. 10: -rho/(n0 dt) Dn/Dt."""

    sign = -1.0


class NormalisedHigherOrderSource(HigherOrderSource, value="hs-normalised"):
    """hs-corrected with Dn/Dt scaled so that it equals -n0 div u on the lattice (Eq. 25 overestimates
    it by (re/dim) sum 1/r / n0, 1.42 at re = 2.1 l0 in 2-D)."""

    sign = -1.0

    def rate(self, pos, vel, nbrs):
        lattice = self.lattice
        return fk.number_density_rate_normalised(pos, vel, nbrs, lattice.re_n, lattice.n0_n,
                                                 lattice.inverse_distance_sum_n)

    def higher_order(self, pos, vel, nbrs, dt):
        return self.sign * self.fluid.rho / (self.lattice.n0_n * dt) * self.rate(pos, vel, nbrs)


#: the ppe_source values of a higher-order source
HIGHER_ORDER_SOURCES = tuple(value for value, variant in PPESource.variants.items()
                             if issubclass(variant, HigherOrderSource))


class ErrorCompensation(Concern):
    """The error-compensating source added to a higher-order one."""

    option = "error_compensation"
    default = "none"
    doc = "the error-compensating source of Khayyer & Gotoh (2011) added to a higher-order source"

    def start(self, pos, vel, nbrs: fk.Neighbours, source: PPESource):
        """What the compensation needs of the state k, before the prediction moves the particles."""
        raise NotImplementedError

    def add(self, total: np.ndarray, start, surface: np.ndarray, stabilisation, source: PPESource, dt: float) -> None:
        """Adds the compensation to ``total`` in place."""
        raise NotImplementedError


class NoCompensation(ErrorCompensation, value="none"):
    """No compensating source."""

    def start(self, pos, vel, nbrs, source):
        return None

    def add(self, total, start, surface, stabilisation, source, dt):
        return None


class CompensatingSource(ErrorCompensation, value="ecs"):
    """s rho/(n0 dt) [|e| Dn/Dt + |Dn/Dt| e], e = (n - n0)/n0 and Dn/Dt (the source's kernel) at the
    start of the step (Khayyer & Gotoh 2011); its coefficients come from the state and vanish at rest."""

    @classmethod
    def validate(cls, options):
        if options.ppe_source not in HIGHER_ORDER_SOURCES:
            raise OptionError(f"error_compensation = 'ecs' compensates the error of a higher-order source; with "
                              f"ppe_source = {options.ppe_source!r} it is not allowed (choose ppe_source = "
                              f"{', '.join(HIGHER_ORDER_SOURCES)}, or error_compensation = 'none')")

    def start(self, pos, vel, nbrs, source):
        """n_k (Eq. 8) and (Dn/Dt)_k with the chosen source's kernel, both within re_n."""
        return fk.number_density(pos, nbrs, self.lattice.re_n), source.rate(pos, vel, nbrs)

    def add(self, total, start, surface, stabilisation, source, dt):
        """At the surface rows of virtual particles n_k is completed by them, as the density-error
        terms are (SurfaceStabilisation.virtual_density)."""
        number_density, rate = start
        number_density = number_density + stabilisation.virtual_density(surface, number_density)
        total += fk.error_compensating_source(number_density, rate, self.lattice.n0_n, self.fluid.rho, dt, source.sign)
