import itertools
import math
import os

import numpy as np
import pytest

# Spinning OpenMP threads make 2 threads slower than 1 on a busy 2-core machine.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")


def perturbed_lattice(dim: int, per_side: int, jitter: float, seed: int, l0: float = 1.0) -> np.ndarray:
    """Square/cubic lattice of spacing l0 with uniform jitter of +-jitter*l0 per coordinate."""
    axes = [np.arange(per_side, dtype=np.float64) * l0] * dim
    pos = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dim)
    rng = np.random.default_rng(seed)
    return np.ascontiguousarray(pos + rng.uniform(-jitter * l0, jitter * l0, size=pos.shape))


def lattice_points(dim: int, re_over_l0: float) -> tuple[np.ndarray, np.ndarray]:
    """Integer offsets k with 0 < |k| < re/l0 and their lengths (l0 = 1), independently of the kernels."""
    span = range(-math.ceil(re_over_l0), math.ceil(re_over_l0) + 1)
    k = np.array([o for o in itertools.product(span, repeat=dim) if any(o)], dtype=float)
    r = np.linalg.norm(k, axis=1)
    return k[r < re_over_l0], r[r < re_over_l0]


@pytest.fixture(params=[2, 3], ids=["2d", "3d"])
def cloud(request):
    """A perturbed lattice with random fields on it, in 2-D and 3-D."""
    dim = request.param
    per_side = 18 if dim == 2 else 8
    pos = perturbed_lattice(dim, per_side, 0.2, seed=dim)
    rng = np.random.default_rng(10 + dim)
    n = len(pos)
    return {
        "dim": dim,
        "pos": pos,
        "p": rng.uniform(-1.0, 3.0, n),
        "u": rng.normal(size=(n, dim)),
        "kind": rng.choice([0, 0, 0, 1, 2], size=n).astype(np.int64),
    }


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist with --dist loadgroup (make test), the tests that use the session's V&V
    run (vv_run, about two minutes) go to one worker, so that the run is made once."""
    for item in items:
        if "vv_run" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.xdist_group("vv_run"))


@pytest.fixture(scope="session")
def vv_run(tmp_path_factory):
    """`mpsval vv` run once with a profile shrunk to seconds; the directory it wrote."""
    from mpsval import cli
    from mpsval.vv import campaign
    from mpsval.vv.validation import CaseRuns

    # a case at three resolutions in ratio 1.5 and one without pressure gauges, three steps each, every
    # preset: the whole path (Dask tasks, their archives, the groups, the three-grid study, the report)
    # in seconds
    test_profile = campaign.Profile("test", {2: (16, 24, 32, 48), 3: (12, 16, 24, 32)}, {2: 400, 3: 600}, (2.1,),
                                    validation={"hydrostatic": CaseRuns((0.06, 0.04, 0.0266), 1.0, max_steps=3),
                                                "surge-front": CaseRuns((0.0365,), 1.0, max_steps=3)})
    out = tmp_path_factory.mktemp("vv")
    with pytest.MonkeyPatch.context() as patch:
        patch.setitem(campaign.PROFILES, "test", test_profile)
        assert cli.main(["vv", "--profile", "test", "--out", str(out), "--workers", "2", "--threads", "1"]) == 0
    return out
