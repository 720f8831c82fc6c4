"""Fixtures of the interoperability tests: the FMUs built once per session, and helpers."""

import os
import shutil
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
#: the systems under test: the checkout's, or $DUALCRANE_SYSTEMS (as the runner reads them)
SYSTEMS = Path(os.environ.get("DUALCRANE_SYSTEMS") or ROOT / "systems")


def copy_system(name, dest: Path, fmu_dir: Path | None = None) -> Path:
    """systems/<name> copied to dest (FMUs, if given, under dest/resources/)."""
    shutil.copytree(SYSTEMS / name, dest, ignore=shutil.ignore_patterns("README.md"))
    if fmu_dir is not None:
        (dest / "resources").mkdir(exist_ok=True)
        for p in Path(fmu_dir).glob("*.fmu"):
            shutil.copy2(p, dest / "resources" / p.name)
    return dest


def metrics_of(columns: dict, Lb1=None, Lb2=None, payload_length=None) -> dict:
    """all_metrics of a result's 'instance.variable' columns (default geometry)."""
    from dualcrane.core.results import FROM_CSV
    from dualcrane.core.geometry import CraneGeometry
    from dualcrane.core.metrics import all_metrics
    g = CraneGeometry()
    core = {FROM_CSV.get(k, k): np.asarray(v, dtype=float) for k, v in columns.items()}
    return all_metrics(core, Lb1 or g.Lb1, Lb2 or g.Lb2, payload_length or g.payload_length)


def jacobi_sampled_after_transfer(location, *, stop_time, step, fmu_dirs=None, parameter_sets=()):
    """Our master in Jacobi mode, recording every Real output twice: as Master.run does
    (right after the steps, before the transfer: libcosim's observer) and after the
    transfer of the inputs (what a host sees that reads outputs after its transfer: Ecos).
    Returns (before, after) column dicts.  A subclass of dualcrane.cosim.master.Master that only
    adds a read after Master._propagate."""
    from dualcrane.cosim import ssp
    from dualcrane.cosim.master import Master

    class PostTransfer(Master):
        def _propagate(self, t, plan, snapshot=False):
            super()._propagate(t, plan, snapshot)
            if not hasattr(self, "_after"):
                self._after_rec, self._after = self._recorders(None), []
            self._after.append(self._read(t, self._after_rec))

    system = ssp.load_system(location)
    try:
        with PostTransfer(system, fmu_dirs=fmu_dirs, algorithm="jacobi", parameter_sets=parameter_sets) as m:
            res = m.run(stop_time, step)
            assert res.ok, res.error
            names = ["time"] + [f"{i.name}.{v.name}" for i, _, vs in m._after_rec for v in vs]
            after = np.array(m._after)
    finally:
        if system.root is not None:
            shutil.rmtree(system.root, ignore_errors=True)
    return res.columns, {n: after[:, j] for j, n in enumerate(names)}


#: Agreement of two hosts running the same Jacobi algorithm: relative to the signal's
#: peak, with an absolute floor for signals that are round-off by construction (the
#: plant's constraint residuals, ~1e-15 m).  The payload accelerations are (tension terms
#: of order g) - g: their round-off scale is g, not their own small peak.  There is
#: round-off at all because the hosts hand the FMUs slightly different times: libcosim
#: t = (k * 10^7 ns) * 1e-9, one ulp off t0 + k h at k = 3, 6, 9, ... (the first output
#: differences appear at t = 0.03 s); Ecos accumulates t += h (3e-13 s off after 20 s);
#: the resonant payload carries that along (1e-9 of g after 20 s).  Measured (libcosim and
#: Ecos, every system of these tests): the worst signal uses 8.5 % of RTOL * scale + ATOL
#: (plant.payload_z_dot of Ecos, Run37: 3.0e-13 m/s against 3.6e-12); the smallest RTOL that
#: passes with this ATOL is 4.8e-11, the smallest ATOL with this RTOL 2.0e-14.  So both sit
#: at about 12x the measured round-off.
RTOL, ATOL = 1e-9, 1e-12
SCALE = {"plant.payload_x_ddot": 9.81, "plant.payload_z_ddot": 9.81, "plant.payload_theta_ddot": 9.81}

#: Metrics of a Jacobi host (libcosim, Ecos) against our default ordered master on
#: ik_compensation/Run37, 20 s at h = 0.01 s: that is the difference of the two coupling
#: algorithms (the host itself equals our Jacobi master to RTOL).  Measured J_L+theta
#: +0.35 %, J_rate +0.0079 %, J_power -0.66 % (libcosim) and -0.61 % (Ecos, which samples
#: after its transfer); 3x that.
HOST_METRICS_TOL = {"J_l_theta": 1.1e-2, "J_rate": 2.5e-4, "J_power": 2e-2}


def assert_same(host, ours, what, time_tol=1e-12):
    assert len(host["time"]) == len(ours["time"]), what
    assert np.max(np.abs(host["time"] - ours["time"])) < time_tol, what
    names = [k for k in host if k not in ("time", "_log")]
    assert names, what
    worst = (0.0, None)
    for k in names:
        a, b = host[k], np.asarray(ours[k])
        scale = max(float(np.max(np.abs(b))), SCALE.get(k, 0.0))
        err = float(np.max(np.abs(a - b)))
        assert err <= RTOL * scale + ATOL, f"{what}: {k}: max |host - fmpy| = {err:.3g} (scale {scale:.3g})"
        if scale > 1e3 * ATOL:  # not the round-off-only residuals
            worst = max(worst, (err / scale, k), key=lambda w: w[0])
    print(f"\n{what}: {len(names)} signals x {len(host['time'])} samples, worst relative difference "
          f"{worst[0]:.2e} ({worst[1]})")
