"""The world of the quadrotor: dynamics, environment and sensor physics.

The dynamics are those of Gardecki, Giernacki, Goslinski and Kasinski, "An adequate
mathematical model of four-rotor flying robot in the context of control simulations",
eqs (1)-(51). Frames: body BF = FLU, earth EF = NWU (see ``sitl.frames``). SI units.

This package knows nothing of the firmware: it meets it only through the link's sensor and
actuator frames (``sitl.samples``, ``sitl.link``). ``sitl.physics.process`` is the physics
process of a two-process vehicle.
"""
