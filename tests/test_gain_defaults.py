"""One set of defaults: every controller and estimator gain that has a parameter defaults to
the parameter's default, so a unit test of a controller tests what flies."""

from __future__ import annotations

import pytest

from firmware_emul.control.altitude import AltitudeGains
from firmware_emul.control.attitude import AttitudeGains
from firmware_emul.control.gains import to_ardupilot
from firmware_emul.control.mixer import MixerGains
from firmware_emul.control.position import PositionGains
from firmware_emul.estimation.attitude import AttitudeFilterGains
from firmware_emul.vehicle.param_defs import default_store

#: Parameters whose default is the SITL world's, not the generic estimator's: the declination
#: of the world's magnetic field at Poznan (the estimator's own default is 0).
WORLD_CALIBRATED = {"COMPASS_DEC"}

#: ArduPilot's "0 = use that one" defaults.
ZERO_MEANS = {"PILOT_SPEED_DN": "PILOT_SPEED_UP"}


@pytest.mark.parametrize("cls", [AttitudeGains, AltitudeGains, PositionGains, MixerGains,
                                 AttitudeFilterGains])
def test_gains_default_to_the_parameter_defaults(cls):
    store = default_store()
    for name, value in to_ardupilot(cls()).items():
        assert name in store.names, f"{cls.__name__}: {name} has no parameter"
        if name in WORLD_CALIBRATED:
            continue
        default = store.as_float(name)
        if default == 0 and name in ZERO_MEANS:
            default = store.as_float(ZERO_MEANS[name])
        assert default == pytest.approx(value, rel=1e-9), (
            f"{cls.__name__}.{name}: dataclass default {value}, parameter default {default}")
