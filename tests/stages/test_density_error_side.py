"""The compression side of the density-error term (``density_error_side = compression``,
mpsval.method.stages.ppe_source): the kernel against Eq. 10 and its twin, the source of the step on
a lattice compressed in one half and spread out in the other, and the virtual particles' gain."""

import numpy as np
import pytest
from test_ppe_source import DT, L0, RHO, lattice, lattice_state

from mpsval.cases.builtin import builtin_case
from mpsval.kernels import compiled as fk
from mpsval.kernels import twins as ref
from mpsval.kernels.constants import ROLE_UNKNOWN
from mpsval.method.options import method_options
from mpsval.method.step import Simulation


def test_kernel_is_eq_10_where_compressed_and_zero_where_spread_out():
    # catches: the wrong side kept (max for min), the sign of Eq. 10 lost, the twin differing
    n0 = 6.0
    nd = n0 * np.array([0.9, 0.99, 1.0, 1.01, 1.1])
    one_sided = fk.compression_source_density(nd, n0, RHO, DT)
    eq10 = fk.ppe_source_density(nd, n0, RHO, DT)
    np.testing.assert_array_equal(one_sided[:3], 0.0)
    np.testing.assert_array_equal(one_sided[3:], eq10[3:])
    assert np.all(one_sided[3:] < 0.0)  # a compression asks for a positive pressure
    np.testing.assert_allclose(one_sided, ref.compression_source_density(nd, n0, RHO, DT), rtol=1e-15, atol=0.0)


@pytest.mark.parametrize("scale", [0.98, 1.02], ids=["compressed", "spread-out"])
def test_the_step_source_keeps_the_higher_order_part_and_the_compression_alone(scale):
    # catches: the option not reaching the source (both sides kept), the higher-order part dropped
    # with the density error, the weight not applied. At rest the higher-order part is 0: the
    # source of an interior particle is the weighted Eq. 10 term where compressed and 0 where spread.
    nd, rate, n0, interior = lattice_state(scale, strain_rate=0.0)
    assert np.all(rate == 0.0)
    case = builtin_case("hydrostatic")
    weight = 0.1
    both = method_options("cmps-hs", {"density_error_weight": weight})
    compression = method_options("cmps-hs", {"density_error_weight": weight, "density_error_side": "compression"})
    pos = lattice(scale)
    sources = {}
    for name, options in (("both", both), ("compression", compression)):
        sim = Simulation(case, options, L0)
        nbrs = fk.neighbours(pos, sim.lattice.re_n)
        number_density = fk.number_density(pos, nbrs, sim.lattice.re_n)
        role = np.full(len(pos), ROLE_UNKNOWN)
        sources[name] = sim.stages.source.source(pos, np.zeros_like(pos), nbrs, number_density, role, DT)[interior]
        assert sim.lattice.n0_n == pytest.approx(n0, rel=1e-12)
    expected = weight * fk.ppe_source_density(nd, n0, RHO, DT)[interior]
    np.testing.assert_allclose(sources["both"], expected, rtol=1e-12)
    if scale < 1.0:
        np.testing.assert_allclose(sources["compression"], expected, rtol=1e-12)
    else:
        assert np.all(expected > 0.0)
        np.testing.assert_array_equal(sources["compression"], 0.0)


def test_virtual_particles_give_a_spread_out_surface_row_no_source_with_the_compression_side():
    # catches: the linear gain -w rho/dt^2 V/n0 kept for the compression side (it would give a
    # surface row below n0 a compression source), or the gain dropped for both sides
    case = builtin_case("hydrostatic")
    weight = 0.1
    nd_surface = np.array([0.7, 0.95, 1.0, 1.05])
    for side in ("both", "compression"):
        sim = Simulation(case, method_options("cmps-hs", {"density_error_weight": weight, "density_error_side": side,
                                                          "free_surface_stabilisation": "virtual-particles"}), L0)
        n0 = sim.lattice.n0_n
        nd = n0 * nd_surface
        surface = np.ones(len(nd), dtype=bool)
        virtual = sim.stages.stabilisation.virtual_density(surface, nd)
        gain = sim.stages.source.virtual_density_gain(nd, virtual, DT)
        linear = -weight * RHO / DT**2 * virtual / n0
        if side == "both":
            np.testing.assert_array_equal(gain, linear)
            assert np.all(gain[:2] < 0.0)
        else:
            np.testing.assert_array_equal(gain, 0.0)  # completed to n0 at most: nothing compressed
