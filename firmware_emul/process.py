"""The firmware process: the emulated flight controller connected to a physics over the link,
and to ground stations over MAVLink.

Main loop: receive a sensor frame, run the firmware on it, send the motor commands back (the
physics can integrate the next frame at once), then serve MAVLink at the firmware's simulated
time. The firmware's clock is the physics' frames and nothing else: when the physics is
silent (paused in a debugger, swapped out, slow) the flight is paused too, while MAVLink
goes on being served at the paused time; the silence is reported once, and only a silence
longer than the link timeout ends the process.
"""

from __future__ import annotations

import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

from firmware_emul.firmware import Firmware
from firmware_emul.logger.storage import LogStorage
from firmware_emul.mavlink.links import InstanceEndpoints, TcpServerLink, UdpOutLink
from firmware_emul.mavlink.server import MavlinkServer
from firmware_emul.mavlink.signing import load_signing_file
from firmware_emul.mavlink.tlog import TlogWriter
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.param_storage import ParamSources, ParamStorage
from sitl.compiled import build_mode
from sitl.link.codec import Hello, LinkError, PeerBye, hello_problem
from sitl.link.ends import FirmwareLink
from sitl.link.kinds import DEFAULT_LINK, LinkPlace, link_kind
from sitl.link.session import DEFAULT_SILENCE_TIMEOUT_S, describe_timeout
from sitl.link.stopping import stop_requests_held
from sitl.link.udp import Address
from sitl.samples import SensorFrame

EXIT_OK = 0  #: the physics ended the run (BYE)
EXIT_CONNECT = 3  #: no physics answered, or the run was refused
EXIT_PHYSICS_LOST = 5  #: the physics stayed silent for the link timeout
EXIT_INTERRUPTED = 130  #: Ctrl-C or SIGTERM

#: How often the loop serves MAVLink while no sensor frame comes [s, wall].
MAVLINK_POLL_S = 0.02


@dataclass(frozen=True)
class FirmwareOptions:
    """How the firmware process is set up.

    Attributes:
        instance: SITL instance N (default ports are offset by it).
        physics: the physics link address (default 127.0.0.1:9002 + 10 N); UDP only.
        link: the transport of the physics link, a name of sitl.link.kinds.LINK_KINDS:
            "udp" or "shm" (shared memory, /dev/shm/hornet-link-N: a physics on the same
            machine, `sitl physics --link shm`).
        params_file: an ArduPilot .parm file, applied over the stored parameters at every
            boot (not stored itself).
        param_store: the instance's persistent parameter store (firmware_emul.vehicle.
            param_storage), or None to keep nothing.
        wipe: empty the store at start, so the run begins from the defaults (ArduPilot's -w).
        outs: extra UDP targets (host, port) for MAVLink.
        host: address the MAVLink links bind and send to (loopback unless asked).
        default_links: the default UDP outs (14550, 14540 + N) and TCP server (5760 + 10 N).
        log_dir: DIR/flight.tlog of every MAVLink message sent and received.
        dataflash_dir: the onboard DataFlash logs (NNNNNNNN.BIN, LASTLOG.TXT); relative
            paths are in the working directory, as ArduPilot SITL's ``logs``.
        signing_key_file: a MAVLink 2 signing key file (signing.py: the key, and the signing
            timestamp the firmware stores in it and restores at start).
        connect_timeout_s: how long to wait for a physics to answer [s, wall].
        silence_report_s: physics silence after which it is reported (once) [s, wall].
        link_timeout_s: physics silence after which the process exits [s, wall]; None waits
            for ever (a paused physics only pauses the flight).
    """

    instance: int = 0
    physics: Address | None = None
    link: str = DEFAULT_LINK
    params_file: str | None = None
    param_store: Path | None = None
    wipe: bool = False
    outs: tuple[Address, ...] = ()
    host: str = "127.0.0.1"
    default_links: bool = True
    log_dir: str | None = None
    dataflash_dir: str = "logs"
    signing_key_file: str | None = None
    connect_timeout_s: float = 30.0
    silence_report_s: float = 1.0
    link_timeout_s: float | None = DEFAULT_SILENCE_TIMEOUT_S


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def accept_run(firmware: Firmware):
    """The HELLO check: protocol sanity, then that the exchange period is the loop period."""

    def check(hello: Hello) -> str | None:
        problem = hello_problem(hello)
        if problem:
            return problem
        if hello.exchange_period_us != firmware.fast_period_us:
            return (f"exchange period {hello.exchange_period_us} us is not the firmware's loop "
                    f"period {firmware.fast_period_us} us (SCHED_LOOP_RATE)")
        return None

    return check


def build_links(options: FirmwareOptions, endpoints: InstanceEndpoints) -> list:
    """The MAVLink links of this run: the default ones, then every --out."""
    links: list = []
    if options.default_links:
        links += [UdpOutLink(target) for target in endpoints.udp_targets]
        links.append(TcpServerLink(endpoints.tcp_bind))
    links += [UdpOutLink(target) for target in options.outs]
    return links


def ready_line(sysid: int, links: list) -> str:
    """`READY sysid=<n> udp=<host:port,...> tcp=<host:port> build=compiled|pure`: the one line
    a launcher or a test waits for (the UDP targets a GCS listens on, the TCP address it
    connects to, and whether the firmware runs the compiled hot path)."""
    udp = ",".join(f"{link.target[0]}:{link.target[1]}" for link in links
                   if isinstance(link, UdpOutLink))
    tcp = ",".join(f"{link.local_address[0]}:{link.local_address[1]}" for link in links
                   if isinstance(link, TcpServerLink))
    return f"READY sysid={sysid} udp={udp} tcp={tcp or '-'} build={build_mode()}"


def make_link(options: FirmwareOptions) -> FirmwareLink:
    """The firmware end of the physics link the options name (ValueError for a bad choice,
    or a physics address on a link that has none)."""
    try:
        return link_kind(options.link).firmware(
            LinkPlace(options.instance, options.physics, name="firmware-emul"))
    except ValueError as error:
        raise ValueError(f"--physics: {error}" if options.physics else str(error)) from None


CONSOLE_SEVERITY_MAX = 2
"""The vehicle's messages of this MAV_SEVERITY or more serious (EMERGENCY 0, ALERT 1, CRITICAL
2: failsafes, a crash, an empty battery, pre-arm failures) are also printed on the console."""


def console_printer(err: TextIO) -> Callable[[int, str], None]:
    """A STATUSTEXT observer that prints the serious ones as ``firmware-emul: TEXT``."""
    def show(severity: int, text: str) -> None:
        if severity <= CONSOLE_SEVERITY_MAX:
            print(f"firmware-emul: {text}", file=err, flush=True)
    return show


def run_firmware(options: FirmwareOptions, out: TextIO | None = None,
                 err: TextIO | None = None,
                 on_frame: Callable[[Firmware, SensorFrame], None] | None = None) -> int:
    """Run the firmware process; return its exit code (see the EXIT_ constants).

    ``on_frame(firmware, frame)``, if given, is called with each new sensor frame before the
    firmware handles it (a test's commands at fixed frames: a deterministic flight without a
    GCS, tests/scripted_firmware.py)."""
    out = out or sys.stdout
    err = err or sys.stderr
    signal.signal(signal.SIGTERM, _interrupt)
    endpoints = InstanceEndpoints.for_instance(options.instance, options.host)
    Path(options.dataflash_dir).mkdir(parents=True, exist_ok=True)  # a bad path fails here
    storage = ParamStorage(options.param_store) if options.param_store is not None else None
    if storage is not None and options.wipe:
        storage.erase()
    sources = ParamSources(storage,
                           Path(options.params_file) if options.params_file else None)
    params = default_store()
    sources.apply(params)
    for warning in sources.warnings:
        print(f"firmware-emul: {warning}", file=err)
    firmware = Firmware(params, sysid=endpoints.sysid, logs=LogStorage(options.dataflash_dir),
                        param_sources=sources)
    link = make_link(options)
    server = None
    reason = "firmware stopped"
    try:
        try:
            hello = link.connect(options.connect_timeout_s, accept=accept_run(firmware))
        except LinkError as error:
            print(f"firmware-emul: {error}", file=err)
            return EXIT_CONNECT
        if hello.sysid != firmware.sysid:
            firmware.params.set("SYSID_THISMAV", hello.sysid)
        firmware.set_sim_seed(hello.seed)  # the noise of SIM_* sensor failures
        if options.signing_key_file:
            load_signing_file(options.signing_key_file)  # a missing or bad file stops here
        tlog = TlogWriter(Path(options.log_dir)) if options.log_dir else None
        server = MavlinkServer(firmware, params, build_links(options, endpoints), firmware.sysid,
                               tlog=tlog, signing_key_file=options.signing_key_file,
                               logs=firmware.logger, param_storage=storage)
        server.observe_statustexts(console_printer(err))
        print(ready_line(firmware.sysid, server.links), file=out, flush=True)
        return _serve(firmware, link, server, options, err, on_frame)
    except KeyboardInterrupt:
        reason = "firmware interrupted"
        return EXIT_INTERRUPTED
    finally:
        with stop_requests_held():
            if server is not None:
                server.close()
            firmware.close()
            link.close(reason)


def _serve(firmware: Firmware, link: FirmwareLink, server: MavlinkServer,
           options: FirmwareOptions, err: TextIO,
           on_frame: Callable[[Firmware, SensorFrame], None] | None) -> int:
    """Answer every sensor frame and serve MAVLink after each one, and every MAVLINK_POLL_S
    while none comes (at the same simulated time: the flight waits for the physics)."""
    silent_since: float | None = None
    reported = False
    timeout = options.link_timeout_s
    answered = 0  # the newest frame answered
    while True:
        try:
            frame = link.recv_sensors(MAVLINK_POLL_S)
        except PeerBye as bye:
            print(f"firmware-emul: {bye}", file=err)
            return EXIT_OK
        if frame is not None:
            if on_frame is not None:
                on_frame(firmware, frame)
            link.send_actuators(firmware.handle(frame))
            answered = frame.frame
            if reported:
                print(f"firmware-emul: physics back at frame {answered}; the flight goes on",
                      file=err)
            silent_since, reported = None, False
        else:
            now = time.monotonic()
            if silent_since is None:
                silent_since = now - MAVLINK_POLL_S
            silence = now - silent_since
            if silence >= options.silence_report_s and not reported:
                print(f"firmware-emul: physics at {link.physics} silent for "
                      f"{options.silence_report_s} s after frame {answered}; the "
                      f"flight is paused until it answers (link timeout "
                      f"{describe_timeout(timeout)})", file=err)
                reported = True
            if timeout is not None and silence >= timeout:
                print(f"firmware-emul: physics at {link.physics} silent for {timeout} s "
                      "(the link timeout); stopping", file=err)
                return EXIT_PHYSICS_LOST
        server.update(firmware.now_us)
