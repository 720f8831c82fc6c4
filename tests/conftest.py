"""Fixtures shared by the test tiers, and the rule for a tier's missing prerequisite.

A test module that needs something outside the Python dependencies (a system library, an
optional host) declares it with ``pytestmark = pytest.mark.prerequisite(what, why, fix)``,
``why`` being None when it is usable and the reason otherwise.  On a developer's machine
such tests skip with that reason; in CI (environment variable CI=true, as CI services
set it and .ci/run exports it) they fail, so that a broken CI image cannot turn a whole
tier green by skipping it.
"""

import os

import pytest


def in_ci() -> bool:
    """True when the environment variable CI says so (true/1/yes, any case)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    # before any fixture is set up, so a skipped tier builds nothing
    for mark in item.iter_markers("prerequisite"):
        what, why, fix = mark.args
        if why is None:
            continue
        if in_ci():
            pytest.fail(f"CI=true and the prerequisite {what} is missing: {why} (fix: {fix})", pytrace=False)
        pytest.skip(f"{what} not usable on this machine: {why} (fix: {fix}; with CI=true this fails)")


def fmu_source_key() -> tuple[str, str]:
    """(key, tree sha256) of what `build_all` builds the FMUs of fmus/ from now: the
    vendored package tree (the sha256 every FMU's stamp carries), every adapter with the
    files it packs, and the wrapper sources. Equal keys: the same FMUs (but for build
    dates), so a session builds them once per key."""
    import hashlib

    from dualcrane.fmu import build as fmubuild

    tree = fmubuild._tree_sha256(fmubuild.PACKAGE_DIR)
    h = hashlib.sha256(tree.encode() + b"\0")
    try:
        h.update(fmubuild.wrapper_id().encode() + b"\0")
    except OSError:  # no wrapper sources: build_all falls back to pythonfmu's binary
        h.update(b"no wrapper\0")
    for adapter in fmubuild.discover_adapters():
        for f in [adapter, *fmubuild.adapter_files(adapter)]:
            for g in ([f] if f.is_file() else fmubuild._tree_files(f, None)):
                h.update(str(g).encode() + b"\0" + g.read_bytes() + b"\0")
    return h.hexdigest(), tree


_SESSION_BUILDS: dict = {}  # fmu_source_key()[0] -> the paths of one build_all


@pytest.fixture(scope="session")
def session_fmus(tmp_path_factory):
    """``session_fmus()``: the paths of every FMU of fmus/ (`build_all`), built once per
    session and source key (`fmu_source_key`), so the fixtures of all tiers share one
    build. Never serves FMUs of other sources: the key is taken again at each call (the
    checkout may be edited while the tests run), a build during which the sources changed
    is not kept, and the served FMUs' stamps must carry the current tree's sha256."""
    from dualcrane.fmu import build as fmubuild

    def current(paths, tree):
        return all(p.is_file() and fmubuild.read_fmu_stamp(p)["sha256"] == tree for p in paths)

    def get() -> list:
        key, tree = fmu_source_key()
        paths = _SESSION_BUILDS.get(key)
        if paths is not None and current(paths, tree):
            return list(paths)
        paths = fmubuild.build_all(tmp_path_factory.mktemp("fmus"))
        if fmu_source_key()[0] == key and current(paths, tree):
            _SESSION_BUILDS[key] = paths
        return list(paths)

    return get


@pytest.fixture(scope="session")
def fmu_dir(session_fmus):
    """Every FMU of fmus/ (fmubuild.build_all, shared: `session_fmus`); $DUALCRANE_FMU_DIR
    points at it, so the master and the CLI use these FMUs."""
    d = session_fmus()[0].parent
    old = os.environ.get("DUALCRANE_FMU_DIR")
    os.environ["DUALCRANE_FMU_DIR"] = str(d)
    yield d
    if old is None:
        os.environ.pop("DUALCRANE_FMU_DIR", None)
    else:
        os.environ["DUALCRANE_FMU_DIR"] = old
