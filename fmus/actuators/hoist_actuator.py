"""FMU adapter: hoist drive (hoist cable length Lh, m) of Eq. IV.12. See README.md."""

from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from actuator_channel import ActuatorChannel  # noqa: E402  (shipped in resources/)


class HoistActuator(ActuatorChannel, fmuvars.FmuStateMixin, Fmi2Slave):
    """Hoist drive of one crane: hoist cable length Lh follows a rate command."""

    description = "dualcrane hoist actuator (Eq. IV.12): hoist cable length Lh in m follows a rate command"
    author = "dualcrane"
    QUANTITY = "hoist cable length Lh"
    UNIT, RATE_UNIT, ACC_UNIT = "m", "m/s", "m/s2"
    POSITION_RANGE = (0.0, 100.0)
