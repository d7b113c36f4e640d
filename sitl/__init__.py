"""Hornet SITL: the quadrotor vehicle, wired from its two sides.

- ``sitl.physics``: the world (dynamics, environment, sensor physics). Knows nothing of the
  firmware.
- ``firmware_emul`` (a package of its own): the emulated flight controller. Knows the world only
  through the link's sensor frames.
- Shared by both, below them: ``sitl.link`` (the versioned packet protocol), ``sitl.samples``
  (the frames it carries), ``sitl.frames`` and ``sitl.geodesy`` (conventions, rotations, geodesy),
  ``sitl.compiled`` (the compiled hot path), ``sitl.argtypes``.
- Above both, the wiring: ``sitl.cli`` (the ``sitl`` command), ``sitl.launcher`` (the two
  processes) and ``sitl.simulation`` (world and firmware stepped in one process).
"""

__version__ = "0.1.0"

from sitl.compiled import activate as _activate_compiled

_activate_compiled()  # before any hot module is imported: load them from a current build
