"""Method options: presets, overrides and refusal of bad values."""

import pytest

from mpsval.method.options import (
    CHOICES,
    PRESETS,
    MethodOptions,
    OptionError,
    method_options,
)
from mpsval.method.stages.ppe_source import PPESource


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_presets_build_and_name_themselves(preset):
    options = method_options(preset)
    assert options.preset_name() == preset
    for concern, value in PRESETS[preset].items():
        assert getattr(options, concern) == value


def test_override_keeps_the_rest_of_the_preset():
    options = method_options("cmps-hs", {"beta": 0.95})
    assert options.beta == 0.95 and options.ppe_source == "hs-normalised"
    assert method_options("cmps-hs", {"viscosity": "sbv"}).preset_name() is None


@pytest.mark.parametrize("field, value, message", [
    ("gradient", "sph", "gradient = 'sph' is not allowed; choose one of standard, cmps, cmps-corrected"),
    ("beta", 1.5, "beta = 1.5 is out of range; allowed 0.5 <= beta <= 1.0"),
    ("courant", float("nan"), "courant = nan is out of range"),
    ("ppe_solver", "gmres", "ppe_solver = 'gmres' is not allowed"),
    ("collision", "yes", "collision must be true or false"),
    ("ppe_max_iterations", 0, "ppe_max_iterations = 0 must be an integer"),
])
def test_bad_values_name_the_field(field, value, message):
    with pytest.raises(OptionError, match=message.replace("(", r"\(").replace(")", r"\)")):
        MethodOptions(**{field: value})


def test_unknown_preset_and_option():
    with pytest.raises(OptionError, match="method = 'isph' is not a preset; choose one of mps, cmps"):
        method_options("isph")
    with pytest.raises(OptionError, match="unknown option"):
        method_options("mps", {"betta": 0.9})


def test_invalid_combination_is_refused():
    with pytest.raises(OptionError, match="density_error_weight"):
        method_options("mps", {"density_error_weight": 0.1})


def test_every_hs_source_has_a_sign():
    signs = {source: PPESource.variants[source].sign for source in CHOICES["ppe_source"] if source != "density"}
    assert set(signs.values()) <= {1.0, -1.0} and set(signs) == {"hs", "hs-corrected", "hs-normalised"}
    # the printed Eq. 26 is the sign-reversed linearisation of Eq. 10
    assert signs["hs"] == -signs["hs-corrected"] == -signs["hs-normalised"]


def test_new_preset_options_and_ranges():
    options = method_options("cmps-hs-hl-wc-asym-vp-shift")
    assert options.compressibility_mach == 0.07672 and not options.collision and options.density_error_weight == 0.1
    assert (options.free_surface, options.shifting) == ("number-density-and-asymmetry", "lind")
    assert (options.laplacian, options.free_surface_stabilisation) == ("hl-normalised", "virtual-particles")
    assert method_options("cmps-hs", {"compressibility_mach": 0.07672, "free_surface": "number-density-and-asymmetry",
                                      "shifting": "lind", "laplacian": "hl-normalised", "density_error_weight": 0.1,
                                      "free_surface_stabilisation": "virtual-particles",
                                      "collision": False}).preset_name() == "cmps-hs-hl-wc-asym-vp-shift"
    assert method_options("cmps-hs", {"shifting": "lind"}).preset_name() == "cmps-hs"
