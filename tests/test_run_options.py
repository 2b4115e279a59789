"""How a run's method and options are resolved from the case and the call, and where on_leave
comes from: the rules that simulate(), the runner and the command line share."""

import dataclasses

import pytest

from mpsval import runner
from mpsval.cases import Case
from mpsval.cases.geometry import Rectangle
from mpsval.method.options import OptionError
from mpsval.method.simulate import simulate
from mpsval.method.step import SimulationError, resolve

# a block thrown sideways at 2 m/s out of a domain 5 cm wider than itself: it leaves in
# about 0.025 s, a few dozen steps; no gravity, so nothing else happens
THROWN = Case(name="thrown", description="a block leaving its domain", fluid=(Rectangle(0.0, 0.0, 0.05, 0.05),),
              dx=0.01, t_end=0.05, gravity=(0.0, 0.0), velocity_offset=(2.0, 0.0), domain=(-0.05, -0.05, 0.1, 0.1),
              method="cmps", options={"beta": 0.9})


def test_a_named_method_keeps_the_case_options_and_the_call_overrides_them():
    # the bug: --method M used to drop the case's [options]
    opts, _, _ = resolve(THROWN, "mps", None, None, None)
    assert opts.gradient == "standard" and opts.beta == 0.9
    opts, _, _ = resolve(THROWN, "mps", None, None, {"beta": 0.95})
    assert opts.beta == 0.95
    opts, _, _ = resolve(THROWN, None, None, None, None)
    assert opts.gradient == "cmps-corrected" and opts.beta == 0.9


def test_option_errors_name_the_field():
    with pytest.raises(OptionError, match=r"options: beta = 2\.0 is out of range"):
        resolve(THROWN, None, None, None, {"beta": 2.0})
    with pytest.raises(OptionError, match="method = 'isph' is not a preset"):
        resolve(THROWN, "isph", None, None, None)


def test_the_resolved_case_of_a_run_keeps_the_case_options(tmp_path):
    resolved = runner.prepare(THROWN, tmp_path / "run", method="mps")
    assert resolved.method == "mps" and resolved.options["beta"] == 0.9
    assert resolved.options["gradient"] == "standard"


def test_simulate_follows_the_case_on_leave():
    # the bug: simulate() ignored the case's on_leave, so the Python API raised where the
    # command line deactivated the particle
    with pytest.raises(SimulationError, match="left the domain"):
        simulate(THROWN)
    result = simulate(dataclasses.replace(THROWN, on_leave="deactivate"))
    assert result.times[-1] >= THROWN.t_end * (1 - 1e-12)  # ran to the end instead of stopping
    last = result.snapshots[-1]
    assert last.step == len(result.stats)
