"""Hornet SITL: the world of the quadrotor (dynamics, environment, sensor physics).

The dynamics are those of Gardecki, Giernacki, Goslinski and Kasinski, "An adequate
mathematical model of four-rotor flying robot in the context of control simulations",
eqs (1)-(51). Frames: body BF = FLU, earth EF = NWU (see ``sitl.frames``). SI units.
"""

__version__ = "0.1.0"

from sitl.compiled import activate as _activate_compiled

_activate_compiled()  # before any hot module is imported: load them from a current build
