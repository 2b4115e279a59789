project('mpsval', 'c', 'fortran',
  version: '0.1.0',
  meson_version: '>=1.4',
  default_options: ['buildtype=release', 'b_ndebug=if-release', 'warning_level=1', 'b_lto=true'],
)

py = import('python').find_installation(pure: false)
py_dep = py.dependency()
omp_dep = dependency('openmp')

# Relative paths: include_directories() refuses absolute paths inside the source tree, which is
# where the project's .venv lives.
incdir_numpy = run_command(py,
  ['-c', 'import os, numpy; print(os.path.relpath(numpy.get_include(), os.environ["MESON_SOURCE_ROOT"]))'],
  check: true, env: {'MESON_SOURCE_ROOT': meson.current_source_dir()},
).stdout().strip()
incdir_f2py = run_command(py,
  ['-c', 'import os, numpy.f2py; print(os.path.relpath(numpy.f2py.get_include(), os.environ["MESON_SOURCE_ROOT"]))'],
  check: true, env: {'MESON_SOURCE_ROOT': meson.current_source_dir()},
).stdout().strip()
np_inc = include_directories(incdir_numpy, incdir_f2py)

subdir('fortran')

install_subdir('mpsval',
  install_dir: py.get_install_dir(),
  exclude_directories: ['__pycache__'],
)
