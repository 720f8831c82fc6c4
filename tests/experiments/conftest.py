"""Fixtures of the study tests."""

import pytest


@pytest.fixture
def hide_checkout_after_packaging(tmp_path, monkeypatch):
    """For the Dask tests: once a study has packaged its cases (`sweep.travelling_tasks`),
    the checkout disappears for whatever starts next -- the LocalCluster's worker sees an
    empty DUALCRANE_SYSTEMS, no FMU folders and its cwd elsewhere -- so a run that still
    looked for a file of the checkout fails.  Returns that empty folder."""
    from dualcrane.experiments import sweep
    empty = tmp_path / "empty"
    empty.mkdir()
    packed = sweep.travelling_tasks

    def then_hide_the_checkout(cases):
        out = packed(cases)
        for var in ("DUALCRANE_SYSTEMS", "DUALCRANE_FMU_DIR", "DUALCRANE_NATIVE_FMU_DIR"):
            monkeypatch.setenv(var, str(empty))
        monkeypatch.chdir(empty)
        return out
    monkeypatch.setattr(sweep, "travelling_tasks", then_hide_the_checkout)
    return empty
