"""Parameters that stay: the instance's persistent parameter store, as ArduPilot's eeprom.

ArduPilot keeps the parameters a ground station saved in its storage (SITL: ``eeprom.bin`` in
the working directory), loads them at boot over the defaults, and writes each one as soon as a
PARAM_SET changes it; ``-w`` wipes them. Here the storage is a `.parm` text file a person can
read and edit, ``params-instance<N>.parm`` in the working directory of the firmware process
(so two instances in one folder keep their own).

What the file holds: every parameter a ground station set with PARAM_SET (``NAME,VALUE``, one
per line, sorted by name), whatever its value. Values from ``--params FILE`` and the ones the
firmware sets itself (SYSID_THISMAV from the instance) are not stored: they are applied again
at every boot.

Boot order (``ParamSources.apply``): the defaults, then the stored values, then ``--params
FILE``, so a ``--params`` file overrides what is stored for this run, and a PARAM_SET of one of
its parameters is stored but loses to the file again at the next boot. (ArduPilot's
``--defaults FILE`` is the other way round: the file changes the defaults and the stored values
win over it.)

A store file that cannot be read (a malformed line, a value out of range) stops the boot with
one line naming the file and the line; the file is left as it is, to be fixed or wiped with
``--wipe`` (ArduPilot, finding its storage corrupt, erases it). An unknown name (a parameter of
an older or newer version) is skipped with a warning and dropped at the next write.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from firmware_emul.vehicle.params import ParamError, ParamStore, ParamValue, write_parm_file

STORE_NAME = "params-instance{instance}.parm"
"""The file name of instance N's store, in the working directory."""

STORE_HEADER = (
    "Hornet SITL parameter store: the parameters a ground station set (NAME,VALUE).",
    "Loaded at boot over the defaults, rewritten on every change; `sitl --wipe` empties it.",
)


def store_path(instance: int, directory: str | os.PathLike[str] = ".") -> Path:
    """Where instance N keeps its parameters: ``DIRECTORY/params-instance<N>.parm``."""
    return Path(directory) / STORE_NAME.format(instance=instance)


class ParamStorage:
    """The persistent parameters of one instance, in the file ``path``.

    ``read`` loads the file (nothing is written); ``record`` stores one parameter and rewrites
    the file; ``erase`` empties it (PREFLIGHT_STORAGE's reset, ``--wipe``). Every write is
    atomic (a temporary file renamed over the store).

    Args:
        path: the store file; it need not exist yet (an absent file stores nothing).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._stored: dict[str, ParamValue] = {}

    @property
    def stored(self) -> dict[str, ParamValue]:
        """A copy of the stored values, by name."""
        return dict(self._stored)

    def read(self, params: ParamStore) -> list[str]:
        """Load the file's values (checked against ``params``' definitions, not applied to it)
        and return one warning per unknown name skipped. An absent file stores nothing.
        ParamError, one line naming the file and line, for anything else wrong with it."""
        if not self.path.exists():
            self._stored = {}
            return []
        try:
            values, unknown = params.read_file(self.path, ignore_unknown=True)
        except ParamError as exc:
            raise ParamError(f"parameter store {exc}; the file is kept as it is: fix it, or "
                             f"start from the defaults with --wipe") from None
        self._stored = dict(sorted(values.items()))
        return [f"parameter store {self.path}: unknown parameter {name!r} skipped"
                for name in unknown]

    def record(self, name: str, value: ParamValue) -> None:
        """Store ``name`` = ``value`` (already checked by the ParamStore) and write the file."""
        self._stored[name] = value
        self._stored = dict(sorted(self._stored.items()))
        self.write()

    def erase(self) -> None:
        """Store nothing (the defaults at the next boot) and write the file."""
        self._stored = {}
        self.write()

    def write(self) -> None:
        """Write the stored values to the file, atomically."""
        write_parm_file(self.path, self._stored, STORE_HEADER)


@dataclass
class ParamSources:
    """Where the parameters of a boot come from, in order: the defaults, the store (if any),
    then an ArduPilot `.parm` file (``--params``). A reboot applies them again.

    Attributes:
        storage: the instance's persistent store, or None (in-process runs keep nothing).
        params_file: the ``--params`` file, or None.
        warnings: what the last ``apply`` skipped (unknown stored names), one line each.
    """

    storage: ParamStorage | None = None
    params_file: Path | None = None
    warnings: list[str] = field(default_factory=list)

    def apply(self, params: ParamStore) -> None:
        """Reset ``params`` to the defaults, then apply the stored values and the file.
        ParamError (one line naming the file and line) if the store or the file is bad;
        ``params`` is then unchanged."""
        stored: dict[str, ParamValue] = {}
        self.warnings = []
        if self.storage is not None:
            self.warnings = self.storage.read(params)
            stored = self.storage.stored
        from_file: dict[str, ParamValue] = {}
        if self.params_file is not None:
            from_file, _ = params.read_file(self.params_file)
        params.reset_defaults()
        params.set_many({**stored, **from_file})
