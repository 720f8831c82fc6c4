"""FMU adapter: luff drive (jib angle beta, rad) of Eq. IV.12. See README.md."""

import math

from pythonfmu import Fmi2Slave

from dualcrane.fmu import runtime as fmuvars

fmuvars.bootstrap(__file__)

from actuator_channel import ActuatorChannel  # noqa: E402  (shipped in resources/)


class LuffActuator(ActuatorChannel, fmuvars.FmuStateMixin, Fmi2Slave):
    """Luff drive of one crane: jib angle beta above the deck follows a rate command."""

    description = "dualcrane luff actuator (Eq. IV.12): jib angle beta in rad follows a rate command"
    author = "dualcrane"
    QUANTITY = "luff angle beta (jib above the deck)"
    UNIT, RATE_UNIT, ACC_UNIT = "rad", "rad/s", "rad/s2"
    POSITION_RANGE = (0.0, math.pi / 2)  # jib from the deck to vertical
