"""How a run's method and options are resolved from the case and the call, and where on_leave
comes from: the rules that simulate(), the runner and the command line share."""

import dataclasses
import json

import netCDF4
import pytest

from mpsval import runner
from mpsval.cases import Case
from mpsval.cases.geometry import Box, Rectangle
from mpsval.io import run_archive as ra
from mpsval.method import options as method_options_module
from mpsval.method.options import MethodOptions, OptionError, resolve
from mpsval.method.simulate import simulate
from mpsval.method.step import Simulation, SimulationError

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


def test_the_case_of_a_run_keeps_what_the_user_wrote(tmp_path):
    # catches: a run directory whose case file holds the resolved options of this version (every
    # field, flattened) instead of the case's own and the call's
    prepared = runner.prepare(THROWN, tmp_path / "run", method="mps", options={"courant": 0.15})
    assert prepared.method == "mps" and prepared.options == {"beta": 0.9, "courant": 0.15}
    opts, _, _ = resolve(prepared, None, None, None, None)
    assert (opts.gradient, opts.beta, opts.courant) == ("standard", 0.9, 0.15)


def test_a_resume_runs_with_the_options_the_archive_recorded(tmp_path, monkeypatch):
    # catches: a resume that resolves the case again (with the presets and defaults of the code at
    # the time of the resume) instead of reading the options the run recorded when it was created
    out = tmp_path / "run"
    case = runner.prepare(dataclasses.replace(THROWN, on_leave="deactivate", t_end=0.01), out, method="mps")
    runner.run(case, out)
    with netCDF4.Dataset(out / ra.PARTICLES) as ds:
        recorded = MethodOptions(**json.loads(ds.getncattr("mpsval_options")))
    assert recorded.gradient == "standard" and recorded.beta == 0.9
    monkeypatch.setitem(method_options_module.PRESETS, "mps", {"gradient": "cmps-corrected"})
    seen = []
    build = Simulation.__init__

    def recording_init(self, case, options, *args, **kwargs):
        seen.append(options)
        build(self, case, options, *args, **kwargs)

    monkeypatch.setattr(Simulation, "__init__", recording_init)
    runner.run(None, out, resume=True, extend_t_end=0.02)
    assert seen == [recorded]


def test_simulate_follows_the_case_on_leave():
    # the bug: simulate() ignored the case's on_leave, so the Python API raised where the
    # command line deactivated the particle
    with pytest.raises(SimulationError, match="left the domain"):
        simulate(THROWN)
    result = simulate(dataclasses.replace(THROWN, on_leave="deactivate"))
    assert result.times[-1] >= THROWN.t_end * (1 - 1e-12)  # ran to the end instead of stopping
    last = result.snapshots[-1]
    assert last.step == len(result.stats)


def test_a_3d_block_thrown_along_y_leaves_its_domain():
    # catches: the domain guard of a 3-D run testing x and z alone (the block leaves along y only)
    thrown = Case(name="thrown-3d", description="a cube leaving its domain along y", fluid=(Box(0.0, 0.0, 0.0, 0.03, 0.03, 0.03),),
                  dx=0.01, t_end=0.03, gravity=(0.0, 0.0, 0.0), velocity_offset=(0.0, 2.0, 0.0),
                  domain=(-0.05, -0.05, -0.05, 0.1, 0.06, 0.1), method="cmps")
    with pytest.raises(SimulationError, match=r"left the domain \[-0\.05, 0\.1\] x \[-0\.05, 0\.06\] x \[-0\.05, 0\.1\] m"):
        simulate(thrown)
    result = simulate(dataclasses.replace(thrown, on_leave="deactivate"))
    last = result.snapshots[-1]
    assert result.times[-1] >= thrown.t_end * (1 - 1e-12)
    # the particles beyond y = 0.06 were frozen where they crossed it, and only those
    beyond = last.pos[:, 1] > 0.06
    assert beyond.sum() >= 9 and not last.vel[beyond].any() and last.vel[~beyond].any()
