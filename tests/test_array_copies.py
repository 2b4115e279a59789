"""The wrappers hand the kernels their arrays without a copy: the f2py boundary takes C-ordered
float64 and int64 arrays as they are (docs/design.md).

Builds the extension once more with -DF2PY_REPORT_ON_ARRAY_COPY=1, which makes f2py print
"copied an array" whenever it has to copy an argument, and runs every wrapper with it.
"""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

SCRIPT = textwrap.dedent("""
    import sys
    sys.meta_path[:] = [f for f in sys.meta_path if type(f).__name__ != "MesonpyMetaFinder"]
    sys.path[:0] = [{package!r}, {tests!r}]
    import numpy as np
    import mpsval._kernels
    from mpsval.kernels import compiled as fk
    assert mpsval._kernels.__file__.startswith({package!r}), mpsval._kernels.__file__
    from conftest import perturbed_lattice
    from test_kernel_boundary import every_output
    for dim in (2, 3):
        pos = perturbed_lattice(dim, 8, 0.1, seed=1)
        nbrs = fk.neighbours(pos, 4.0)
        n0, lam = fk.reference_lattice(dim, 3.1)
        every_output(pos, nbrs, n0, lam)
    print("wrappers done", flush=True)
    # positive control: a C-ordered (dim, n) array must be copied, and reported
    fk._api.api_count_neighbours(pos=np.ascontiguousarray(np.random.rand(2, 5)), radius=1.0)
""")


@pytest.mark.slow
def test_wrappers_make_no_array_copies(tmp_path):
    meson = shutil.which("meson", path=str(Path(sys.executable).parent)) or shutil.which("meson")
    assert meson, "meson (a pinned build requirement) is not installed"
    build = tmp_path / "build"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run([meson, "setup", str(build), "-Dc_args=-DF2PY_REPORT_ON_ARRAY_COPY=1"], cwd=ROOT,
                   check=True, capture_output=True, env=env)
    subprocess.run([meson, "compile", "-C", str(build)], check=True, capture_output=True, env=env)
    package = tmp_path / "package"
    shutil.copytree(ROOT / "mpsval", package / "mpsval", ignore=shutil.ignore_patterns("__pycache__", "*.toml"))
    for extension in (build / "fortran").glob("_kernels*.so"):
        shutil.copy(extension, package / "mpsval")
    script = SCRIPT.format(package=str(package), tests=str(ROOT / "tests"))
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, check=True)
    wrappers, control = (out.stdout + out.stderr).split("wrappers done")
    assert "copied an array" not in wrappers
    assert "copied an array" in control
