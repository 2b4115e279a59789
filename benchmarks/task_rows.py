"""The validation rows of one campaign run's archive (``runs/<case>/<preset>/dx*.nc`` of a V&V output
directory), computed by the V&V layer of this checkout, with each row's check against its rule.

A run archived by an earlier solver is not reused by the campaign (its key holds the solver's
fingerprint); this reads its rows without running it again, for example after a change of the V&V
layer alone.

    .venv/bin/python benchmarks/task_rows.py reports/vv-dam-break-kleefsman-finest/runs/dam-break-kleefsman/cmps-hs/dx27.5mm.nc
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mpsval.io.task_archive import task_attributes
from mpsval.vv import validation
from mpsval.vv.reference_data import data_dir
from mpsval.vv.tasks import RunRecord
from mpsval.vv.validation.spec import CHECK_MEANINGS, NO_REFERENCE

#: check flag -> word, from the archive's flag meanings
CHECK_WORDS = dict(zip(range(NO_REFERENCE, NO_REFERENCE + 4), CHECK_MEANINGS.split(), strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("archive", type=Path, help="a run's task archive")
    parser.add_argument("--data-dir", type=Path, help="experimental data (default: $MPSVAL_DATA or ../shared/data)")
    parser.add_argument("--profile", choices=("quick", "full"), default="full",
                        help="the profile whose gates the rows follow (default: full)")
    args = parser.parse_args()
    record = RunRecord.read(args.archive)
    spec = validation.SPECS[record.case.name]
    refs, _ = spec.experiment(args.data_dir or data_dir())
    print(f"{record.case.name}, {record.preset}, dx = {record.dx:g} m, {record.status}; run by "
          f"{task_attributes(args.archive).get('source', 'an unrecorded source')}")
    for row in spec.rows(record, refs, record.preset, args.profile):
        check = CHECK_WORDS[validation.check_of(spec.rules[row.metric], row.simulated, row.reference)]
        print(f"{row.metric:34s} {row.simulated:12.5g} {row.reference:12.5g}  {spec.rules[row.metric].unit:3s} "
              f"{'gated ' if row.gated else ''}{check}")


if __name__ == "__main__":
    main()
