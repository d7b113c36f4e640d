"""Sensor physics: the world's truth turned into the records of ``sitl.samples``.

One module per sensor, each with a frozen parameter dataclass (defaults imitate a named part)
and a model class ``XModel(params, noise)`` whose ``sample(t_us, ...)`` returns the sample in
MAVLink frames (FRD/NED, SI). All models draw from one :class:`GaussianStream` built on the
world's seeded ``numpy.random.Generator``. See docs/sensors.md.
"""

from sitl.physics.sensors.baro import BaroModel, BaroParams
from sitl.physics.sensors.gps import FIX_3D, GpsModel, GpsParams
from sitl.physics.sensors.imu import STANDARD_GRAVITY, ImuModel, ImuParams
from sitl.physics.sensors.mag import MagModel, MagParams
from sitl.physics.sensors.noise import DriftingBias, GaussianStream
from sitl.physics.sensors.power import PowerMeterModel, PowerMeterParams

__all__ = [
    "FIX_3D",
    "STANDARD_GRAVITY",
    "BaroModel",
    "BaroParams",
    "DriftingBias",
    "GaussianStream",
    "GpsModel",
    "GpsParams",
    "ImuModel",
    "ImuParams",
    "MagModel",
    "MagParams",
    "PowerMeterModel",
    "PowerMeterParams",
]
