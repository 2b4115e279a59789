"""The codes mirrored in mpsval.kernels.constants equal those the Fortran modules define."""

import re

from mpsval.kernels import compiled as fk
from mpsval.kernels import constants

MIRRORED = re.compile(r"^(KIND|ROLE|INFO)_[A-Z_]+$")


def test_api_constants_outputs_are_the_names_wrapped():
    # f2py's signature line lists the outputs of api_constants in their Fortran order
    signature = fk._api.api_constants.__doc__.splitlines()[0]
    outputs = signature.split("=")[0].strip().split(",")
    assert tuple(outputs) == fk.CONSTANT_NAMES


def test_python_mirrors_equal_fortran():
    fortran = fk.constants()
    python = {name.lower(): getattr(constants, name) for name in dir(constants)
              if MIRRORED.match(name) and name != "INFO_MESSAGES"}
    assert python == fortran


def test_every_info_code_has_a_message():
    codes = {value for name, value in fk.constants().items() if name.startswith("info_")}
    assert set(constants.INFO_MESSAGES) == codes - {constants.INFO_OK}
