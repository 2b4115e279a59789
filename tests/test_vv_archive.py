"""The V&V archive: groups, provenance, and reading it back with xarray."""

import json

import numpy as np
import pytest
import xarray as xr

import mpsval
from mpsval.io import vv_archive as archive
from mpsval.io.provenance import provenance
from mpsval.kernels import compiled as kernels


@pytest.fixture(scope="module")
def path(vv_run):
    return vv_run / "vv.nc"


def test_groups_read_with_open_datatree(path):
    with xr.open_datatree(path, engine="netcdf4") as tree:
        assert {"convergence", "conservation"} <= set(tree.children)


def test_root_attributes_carry_provenance(path):
    with xr.open_datatree(path, engine="netcdf4") as tree:
        attrs = dict(tree.attrs)
    assert attrs["Conventions"] == "CF-1.11, ACDD-1.3"
    assert attrs["source"].startswith(f"mpsval {mpsval.__version__} (git ")
    assert attrs["git_commit"] in attrs["source"]
    assert attrs["omp_threads_used"] == kernels.threads()[1]
    assert attrs["profile"] == "test"
    options = json.loads(attrs["campaign_options"])
    assert options["per_side"]["2"] == [16, 24, 32, 48]
    for key in ("title", "summary", "history", "references", "date_created"):
        assert attrs[key]


def test_convergence_group_layout(path):
    with xr.open_dataset(path, group="convergence", engine="netcdf4") as conv:
        check_convergence_layout(conv)


def check_convergence_layout(conv):
    dims5 = ("space_dim", "operator", "distribution", "re_over_l0", "level")
    assert conv.error_l2.dims == dims5 and conv.error_linf.dims == dims5
    for name in ("observed_order_l2", "observed_order_linf", "expected_order", "order_check"):
        assert conv[name].dims == dims5[:4]
    for name in ("order_min", "order_max", "order_rule"):
        assert conv[name].dims == ("operator", "distribution")
    assert conv.consistency_ratio.dims == ("space_dim", "consistency_check", "re_over_l0")
    assert set(conv.distribution.values) == {"regular", "perturbed-0.05", "perturbed-0.10", "perturbed-0.25", "relaxed"}
    assert "gradient_cmps" in conv.operator.values and "laplacian" in conv.operator.values
    # every distribution in 2-D and 3-D, the relaxed one too
    assert np.isfinite(conv.error_l2.sel(distribution=["perturbed-0.25", "relaxed"])).all()


def test_conservation_group_layout(path):
    with xr.open_dataset(path, group="conservation", engine="netcdf4") as cons:
        assert cons.pairwise_linear_momentum.dims == ("space_dim", "method")
        assert "gradient=cmps" in cons.method.values
        assert float(cons.pairwise_linear_momentum.sel({"space_dim": 3, "method": "gradient=cmps"})) <= 1e-13


def test_reading_the_tree_leaves_other_handles_of_the_file_usable(path):
    with xr.open_dataset(path, group="convergence", engine="netcdf4") as conv:
        archive.read_vv_archive(path)
        assert np.isfinite(conv.error_l2.values).any()


def test_groups_can_be_added_and_round_trip(tmp_path):
    # /validation/<case> and /experiment/<case> are added through the same writer
    conv = xr.Dataset({"error": (("level",), np.array([0.1, 0.025]))}, coords={"level": [0, 1]})
    case = xr.Dataset({"peak_time": ((), 0.342, {"units": "s"})})
    out = archive.write_vv_archive(tmp_path / "a.nc", {"convergence": conv, "validation/dam_break": case},
                                   profile="quick", options={"levels": [1, 2]})
    tree = archive.read_vv_archive(out)
    xr.testing.assert_identical(tree["convergence"].to_dataset(), conv)
    assert float(tree["validation/dam_break"].to_dataset().peak_time) == 0.342
    with xr.open_dataset(out, group="validation/dam_break") as reread:
        assert reread.peak_time.attrs["units"] == "s"
    assert not (tmp_path / "a.nc.part").exists()


def test_provenance_names_commit_and_threads():
    prov = provenance()
    assert prov["mpsval_version"] == mpsval.__version__
    assert prov["git_commit"] == "unknown" or len(prov["git_commit"].split("+")[0]) == 40
    assert prov["omp_max_threads"] >= 1
