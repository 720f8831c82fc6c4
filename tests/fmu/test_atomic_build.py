"""FMU builds are atomic and safe to run concurrently (issue #12, "Archives and temp files").

Several processes build into one folder at once (a sweep's workers, two CLI runs,
``dualcrane run`` while ``build-fmus`` runs) and a build may fail or be killed: every FMU is
written to a uniquely named ``*.fmu.tmp`` in its folder, checked and renamed over the
FMU (`dualcrane.fmu.build.atomic_output`). Checked here on the small toy FMU
(fmus/_toy), built in spawned processes so this process imports no adapter:

(a) two processes building the same FMU into the same folder at the same moment both
    succeed, and the FMU is complete with the stamp of a single build;
(b) a build that fails (an exception, KeyboardInterrupt) or is terminated halfway through
    writing leaves the previous FMU byte for byte and no temporary; a SIGKILLed one leaves
    the previous FMU and at most a ``*.fmu.tmp``, which the next build removes once it is
    stale (`STALE_TMP_AGE`) and keeps while it may belong to a running build;
(c) a reader opening the FMU again and again while another process rebuilds it always
    finds a complete zip.

Writing in place (``atomic_output`` yielding the destination itself) fails (a) with
BadZipFile in a worker and (c) with truncated zips seen by the reader.
"""

import multiprocessing as mp
import os
import signal
import sys
import time
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TOY = ROOT / "fmus" / "_toy" / "toy.py"
NAME = "ToyLag.fmu"
#: the smallest model with a native flavour
HOLD = ROOT / "fmus" / "hold_controller"
#: builds per worker in (a): three simultaneous starts (each build ~1 s)
ROUNDS = 3
#: rebuilds under the reader in (c)
REBUILDS = 4
#: a worker's wall-time limit (s) on two busy cores
TIMEOUT = 120


# --------------------------------------------------------------------------------------
# worker functions (spawned processes import this module by name)
# --------------------------------------------------------------------------------------
def _build(out, binary, barrier, rounds):
    from dualcrane.fmu.build import build_fmu

    for _ in range(rounds):
        if barrier is not None:
            barrier.wait(timeout=TIMEOUT)  # both workers start each build at the same moment
        try:
            build_fmu(TOY, out, isolated=False, wrapper_binary=binary)
        except BaseException:
            if barrier is not None:
                barrier.abort()  # the other worker fails now instead of waiting for this one
            raise


def _build_native(reference, out, barrier):
    from dualcrane.fmu import native

    barrier.wait(timeout=TIMEOUT)
    try:
        native.build_native_fmu(HOLD / "native", reference, Path(out) / "HoldController.fmu", ("linux64",))
    except BaseException:
        barrier.abort()
        raise


def _slow_member_writes(delay, fail_after=None, exc=None):
    """Slow down (and optionally fail) every zip member write of this process: the
    temporary FMU then exists for a while, half written."""
    original = zipfile.ZipFile.writestr
    calls = [0]

    def writestr(self, *args, **kwargs):
        calls[0] += 1
        if fail_after is not None and calls[0] > fail_after:
            raise exc
        time.sleep(delay)
        return original(self, *args, **kwargs)

    zipfile.ZipFile.writestr = writestr


def _build_failing(out, binary, kind):
    """A build whose writing of the final zip fails after a few members: ``disk full``
    (OSError) or ``interrupt`` (KeyboardInterrupt, a BaseException)."""
    exc = OSError(28, "No space left on device") if kind == "disk full" else KeyboardInterrupt()
    _slow_member_writes(0.0, fail_after=5, exc=exc)
    _build(out, binary, None, 1)


def _build_slowly(out, binary):
    # as the build subprocess of build_fmu does: SIGTERM unwinds, so cleanups run
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    _slow_member_writes(0.05)
    _build(out, binary, None, 1)


# --------------------------------------------------------------------------------------
# fixtures and helpers
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def binary():
    """The wrapper binary, compiled once here (the workers do not compile it)."""
    from dualcrane.fmu.build import compile_wrapper

    return str(compile_wrapper())


@pytest.fixture(scope="module")
def single(tmp_path_factory, binary):
    """One build on its own: the reference FMU."""
    from dualcrane.fmu.build import build_fmu

    return build_fmu(TOY, tmp_path_factory.mktemp("single"), wrapper_binary=Path(binary))


def _spawn(target, *args):
    p = mp.get_context("spawn").Process(target=target, args=args)
    p.start()
    return p


def _join(p):
    p.join(TIMEOUT)
    if p.is_alive():
        p.kill()
        p.join()
        pytest.fail(f"worker {p.name} did not end within {TIMEOUT} s")
    return p.exitcode


def _previous(single, folder: Path) -> bytes:
    """Put the reference FMU into ``folder`` as the previous build; its bytes."""
    folder.mkdir(parents=True, exist_ok=True)
    data = Path(single).read_bytes()
    (folder / NAME).write_bytes(data)
    return data


def _complete(path: Path) -> None:
    """Fail unless ``path`` is a complete zip (every CRC) with a parseable modelDescription
    (this test's own check, independent of the build's)."""
    from xml.etree import ElementTree as ET

    with zipfile.ZipFile(path) as zf:
        assert zf.testzip() is None
        assert ET.fromstring(zf.read("modelDescription.xml")).tag == "fmiModelDescription"


def _wait_for_temporary(folder: Path, p) -> Path:
    deadline = time.monotonic() + TIMEOUT
    while time.monotonic() < deadline and p.is_alive():
        found = list(folder.glob("*.fmu.tmp"))
        if found:
            return found[0]
        time.sleep(0.01)
    pytest.fail("the build never wrote its temporary FMU")


# --------------------------------------------------------------------------------------
# (a) concurrent builds
# --------------------------------------------------------------------------------------
def test_two_processes_building_one_fmu_into_one_folder_both_succeed(tmp_path, binary, single):
    from dualcrane.fmu.build import read_fmu_stamp

    out = tmp_path / "shared"  # does not exist yet: both create it (a first-time build)
    barrier = mp.get_context("spawn").Barrier(2)
    workers = [_spawn(_build, str(out), binary, barrier, ROUNDS) for _ in range(2)]
    assert [_join(p) for p in workers] == [0, 0]
    _complete(out / NAME)
    assert read_fmu_stamp(out / NAME) == read_fmu_stamp(single)
    with zipfile.ZipFile(out / NAME) as a, zipfile.ZipFile(single) as b:
        assert sorted(a.namelist()) == sorted(b.namelist())
    assert sorted(p.name for p in out.iterdir()) == [NAME]  # no temporary left


# --------------------------------------------------------------------------------------
# (b) failed, terminated and killed builds
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["disk full", "interrupt"])
def test_a_build_failing_halfway_leaves_the_previous_fmu_and_no_temporary(tmp_path, binary, single, kind):
    before = _previous(single, tmp_path)
    assert _join(_spawn(_build_failing, str(tmp_path), binary, kind)) != 0
    assert (tmp_path / NAME).read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == [NAME]


def test_a_terminated_build_cleans_up_and_a_killed_ones_temporary_goes_when_stale(tmp_path, binary, single):
    from dualcrane.fmu.build import STALE_TMP_AGE, build_fmu, read_fmu_stamp

    before = _previous(single, tmp_path)
    # SIGTERM while the temporary is half written: the build unwinds and removes it
    p = _spawn(_build_slowly, str(tmp_path), binary)
    _wait_for_temporary(tmp_path, p)
    p.terminate()
    assert _join(p) == 143
    assert (tmp_path / NAME).read_bytes() == before
    assert sorted(x.name for x in tmp_path.iterdir()) == [NAME]

    # SIGKILL: no cleanup can run; the FMU is still the previous one, the leftover a *.fmu.tmp
    p = _spawn(_build_slowly, str(tmp_path), binary)
    leftover = _wait_for_temporary(tmp_path, p)
    p.kill()
    assert _join(p) == -signal.SIGKILL
    assert (tmp_path / NAME).read_bytes() == before
    assert leftover.exists()
    young = tmp_path / "ToyLag.running.fmu.tmp"  # as if another build were writing it now
    young.write_bytes(b"PK")
    old = time.time() - STALE_TMP_AGE - 60
    os.utime(leftover, (old, old))
    build_fmu(TOY, tmp_path, wrapper_binary=Path(binary))
    assert not leftover.exists()
    assert young.exists()
    _complete(tmp_path / NAME)
    assert read_fmu_stamp(tmp_path / NAME) == read_fmu_stamp(single)


# --------------------------------------------------------------------------------------
# (c) readers during a rebuild
# --------------------------------------------------------------------------------------
def test_a_reader_never_sees_a_partial_fmu_while_it_is_rebuilt(tmp_path, binary, single):
    _previous(single, tmp_path)
    p = _spawn(_build, str(tmp_path), binary, None, REBUILDS)
    reads, bad = 0, []
    while p.is_alive():
        try:
            with zipfile.ZipFile(tmp_path / NAME) as zf:
                if zf.testzip() is not None:
                    bad.append("corrupt member")
                zf.read("modelDescription.xml")
            reads += 1
        except (OSError, zipfile.BadZipFile, KeyError) as exc:
            bad.append(repr(exc))
    assert _join(p) == 0
    assert bad == []
    assert reads > 10 * REBUILDS  # the reader did overlap the rebuilds


# --------------------------------------------------------------------------------------
# the native flavour: the same atomic write
# --------------------------------------------------------------------------------------
def test_native_builds_run_concurrently_and_a_failed_one_leaves_the_previous_fmu(tmp_path, binary, monkeypatch):
    from dualcrane.fmu import native
    from dualcrane.fmu.build import build_fmu

    reference = build_fmu(HOLD / "hold_controller.py", tmp_path / "py", wrapper_binary=Path(binary))
    out = tmp_path / "native"
    barrier = mp.get_context("spawn").Barrier(2)
    workers = [_spawn(_build_native, str(reference), str(out), barrier) for _ in range(2)]
    assert [_join(p) for p in workers] == [0, 0]
    fmu = out / "HoldController.fmu"
    _complete(fmu)
    with zipfile.ZipFile(fmu) as zf:
        assert "binaries/linux64/HoldController.so" in zf.namelist()
    assert sorted(p.name for p in out.iterdir()) == [fmu.name]

    # writing the binary into the zip fails (a full disk): the previous FMU stays as it was
    before = fmu.read_bytes()

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(zipfile.ZipFile, "write", full)
    with pytest.raises(OSError, match="No space left"):
        native.build_native_fmu(HOLD / "native", reference, fmu, ("linux64",))
    assert fmu.read_bytes() == before
    assert sorted(p.name for p in out.iterdir()) == [fmu.name]
