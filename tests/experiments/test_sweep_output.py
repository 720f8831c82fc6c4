"""A sweep summary that cannot be written is one message naming the file (#12: no traceback
for a full disk), not an OSError after the cases ran."""

import os

import pytest

from dualcrane.cosim.output import OutputError
from dualcrane.experiments.sweep import run_sweep


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (a disk that is always full)")
def test_a_full_disk_is_an_output_error_naming_the_summary():
    with pytest.raises(OutputError, match=r"cannot write the sweep summary /dev/full: No space left on device "
                                          r"\(0 of 0 case rows written\)"):
        run_sweep([], "/dev/full", jobs=1)
