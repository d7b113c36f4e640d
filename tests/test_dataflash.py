"""The onboard DataFlash log: ArduPilot's format read by pymavlink's DFReader, the rules of
LOG_BITMASK / LOG_DISARMED / LOG_FILE_DSRMROT, the log files' numbering, the values against the
truth and the telemetry of the same flight, and the download over MAVLink (real TCP sockets, a
pymavlink client) byte for byte."""

from __future__ import annotations

import csv
import math
import os
from collections import Counter
from pathlib import Path

import pytest

os.environ["MAVLINK20"] = "1"

from pymavlink import DFReader, mavutil  # noqa: E402

from firmware_emul.logger import structure as ls  # noqa: E402
from firmware_emul.logger.onboard import TLOG_EPOCH_S, gps_time  # noqa: E402
from firmware_emul.logger.storage import LogStorage  # noqa: E402
from firmware_emul.mavlink.links import TcpServerLink  # noqa: E402
from firmware_emul.mavlink.tlog import TLOG_EPOCH_US  # noqa: E402
from firmware_emul.vehicle.modes import Mode  # noqa: E402
from firmware_emul.vehicle.param_defs import default_store  # noqa: E402
from gcs_tools.runner import fly  # noqa: E402
from gcs_tools.scenario import load_scenario  # noqa: E402
from sitl.frames import euler_paper_to_ned  # noqa: E402
from sitl.simulation import InProcessSim  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def read_log(path: Path) -> list:
    """Every message of a .BIN, in order, as DFReader gives them."""
    reader = DFReader.DFReader_binary(str(path))
    out = []
    while (m := reader.recv_msg()) is not None:
        out.append(m)
    return out


def counts(path: Path) -> Counter:
    return Counter(m.get_type() for m in read_log(path))


def ground_sim(tmp_path: Path, **params: float) -> InProcessSim:
    store = default_store()
    for name, value in params.items():
        store.set(name, value)
    return InProcessSim(params=store, dataflash_dir=tmp_path / "logs")


# -- the format --------------------------------------------------------------------------


def test_every_message_type_is_defined_with_units_and_fits_its_fmt(tmp_path):
    path = tmp_path / "header.BIN"
    path.write_bytes(ls.header_messages(0))
    reader = DFReader.DFReader_binary(str(path))
    names = {f.name for f in reader.formats.values()}
    assert names == {s.name for s in ls.STRUCTURES}
    for s in ls.STRUCTURES:
        fmt = reader.formats[s.msg_type]
        assert (fmt.format, fmt.columns, fmt.len) == (s.format, s.labels.split(","), s.length)
        assert s.length < 256 and len(s.format) <= 16 and len(s.labels) <= 64
    att = reader.formats[ls.ATT.msg_type]
    assert att.units[:3] == ["µs", "deg", "deg"]  # FMTU, UNIT and MULT reached DFReader
    assert reader.formats[ls.GPS.msg_type].units[7:9] == ["deglatitude", "deglongitude"]


def test_gps_week_and_ms_of_the_log_epoch():
    # 2025-01-01T00:00:00Z is GPS week 2347, 259218 s into it (18 leap seconds)
    assert gps_time(0) == (2347, 259_218_000)
    assert gps_time(1_500_000) == (2347, 259_219_500)


def test_storage_numbers_files_and_lastlog_as_ardupilot(tmp_path):
    storage = LogStorage(tmp_path / "logs")
    assert storage.entries() == [] and storage.last_number() == 0
    for payload in (b"a" * 10, b"b" * 20):
        storage.start().write(payload)
    storage.stop()
    assert sorted(p.name for p in (tmp_path / "logs").iterdir()) == [
        "00000001.BIN", "00000002.BIN", "LASTLOG.TXT"]
    assert (tmp_path / "logs" / "LASTLOG.TXT").read_bytes() == b"2\r\n"
    entries = storage.entries()
    assert [(e.id, e.number, e.size) for e in entries] == [(1, 1, 10), (2, 2, 20)]
    assert storage.read(entries[1], 5, 100) == b"b" * 15
    assert storage.erase_all() == 2 and storage.entries() == []
    assert LogStorage(tmp_path / "logs").start().number == 1  # numbering restarts


# -- what is logged, when ----------------------------------------------------------------


def test_no_log_on_the_ground_by_default(tmp_path):
    sim = ground_sim(tmp_path)
    sim.run_for(3.0)
    sim.close()
    assert not (tmp_path / "logs").exists() or not list((tmp_path / "logs").glob("*.BIN"))


def test_log_disarmed_logs_from_boot_at_arducopter_rates(tmp_path):
    sim = ground_sim(tmp_path, LOG_DISARMED=1)
    sim.run_for(3.0)
    sim.close()
    messages = read_log(tmp_path / "logs" / "00000001.BIN")
    c = Counter(m.get_type() for m in messages)
    print(dict(c))
    assert c["FMT"] == len(ls.STRUCTURES) and c["FMTU"] == len(ls.STRUCTURES) - 1
    assert c["PARM"] == sim.firmware.params.count
    assert c["ATT"] == c["RATE"] == c["XKF1"] == c["CTUN"] == c["BARO"] == 30  # 10 Hz
    assert c["IMU"] == 75  # 25 Hz
    assert c["GPS"] >= 10  # every fix (5 Hz) once the receiver talks
    assert c["PIDR"] == 0 and c["PSCN"] == 0  # PID bit off; no position mode
    mode = next(m for m in messages if m.get_type() == "MODE")
    assert (mode.ModeNum, mode.Rsn) == (int(Mode.STABILIZE), 31)  # STARTUP
    times = [m.TimeUS for m in messages if m.get_type() == "ATT"]
    assert times == [100_000 * k for k in range(1, 31)]  # simulated time
    reader = DFReader.DFReader_binary(str(tmp_path / "logs" / "00000001.BIN"))
    while reader.recv_msg() is not None:
        pass
    # the firmware's MSG names a copter: DFReader (mavlogdump, MAVExplorer) names the modes
    assert reader.mav_type == mavutil.mavlink.MAV_TYPE_QUADROTOR
    assert reader.flightmode == "STABILIZE"


def test_log_bitmask_selects_the_groups(tmp_path):
    sim = ground_sim(tmp_path / "none", LOG_DISARMED=1, LOG_BITMASK=0)
    sim.run_for(2.0)
    sim.close()
    c = counts(tmp_path / "none" / "logs" / "00000001.BIN")
    assert not {"ATT", "RATE", "IMU", "GPS", "BARO", "MAG", "BAT", "CTUN", "RCOU"} & set(c)
    assert c["XKF1"] == 20 and c["PARM"] > 0 and c["MODE"] == 1

    sim = ground_sim(tmp_path / "fast", LOG_DISARMED=1, LOG_BITMASK=1 | 1 << 12)
    sim.run_for(2.0)
    sim.close()
    c = counts(tmp_path / "fast" / "logs" / "00000001.BIN")
    assert c["ATT"] == c["RATE"] == c["PIDR"] == c["PIDA"] == 1000  # every fast loop
    assert c["XKF1"] == 50  # 25 Hz with ATTITUDE_FAST
    assert "IMU" not in c and "GPS" not in c


def test_position_origins_vibration_motors_and_performance(tmp_path):
    sim = ground_sim(tmp_path, LOG_DISARMED=1)
    fw = sim.firmware
    sim.run_for(10.5)
    tel = fw.telemetry()
    sim.close()
    messages = read_log(tmp_path / "logs" / "00000001.BIN")
    c = Counter(m.get_type() for m in messages)
    assert c["VIBE"] == c["MOTB"] == c["XKF1"] == 105  # 10 Hz, no bitmask bit for XKF1
    assert c["POS"] == c["AHR2"] == 105  # a position from the first fix (0.1 s)
    by_type: dict[str, list] = {}
    for m in messages:
        by_type.setdefault(m.get_type(), []).append(m)
    pos, ahr2, att = by_type["POS"][-1], by_type["AHR2"][-1], by_type["ATT"][-1]
    assert pos.TimeUS == ahr2.TimeUS == att.TimeUS == 10_500_000 == tel.t_us
    assert (pos.Lat, pos.Lng) == pytest.approx((tel.lat_deg, tel.lon_deg), abs=1.5e-7)
    assert pos.Alt == pytest.approx(tel.alt_msl_m, abs=1e-4)  # GLOBAL_POSITION_INT's
    assert pos.RelHomeAlt == pytest.approx(tel.relative_alt_m, abs=1e-4)
    assert pos.RelOriginAlt == pytest.approx(tel.alt_msl_m - tel.origin[2], abs=1e-4)
    assert (ahr2.Roll, ahr2.Pitch, ahr2.Yaw) == pytest.approx((att.Roll, att.Pitch, att.Yaw),
                                                              abs=0.01)
    assert (ahr2.Lat, ahr2.Lng, ahr2.Alt) == (pos.Lat, pos.Lng, pos.Alt)
    assert (ahr2.Q1, ahr2.Q2, ahr2.Q3, ahr2.Q4) == pytest.approx(tel.quaternion, abs=1e-6)
    origins = {m.Type: (m.Lat, m.Lng, m.Alt) for m in by_type["ORGN"]}
    assert c["ORGN"] == 2  # Type 0 the EKF origin, 1 home [deg, deg, m]
    assert origins[0] == pytest.approx(fw.origin, abs=1e-2)  # Alt in cm
    assert origins[1] == pytest.approx(fw.frame.home, abs=1e-2)
    vibe = by_type["VIBE"][-1]
    assert (vibe.VibeX, vibe.VibeY, vibe.VibeZ) == pytest.approx(
        fw.sensors.imu.vibration.levels(), rel=1e-6)
    assert {(m.LiftMax, m.BatVolt, m.FailFlags) for m in by_type["MOTB"]} == {(1.0, 1.0, 2)}
    (pm,) = by_type["PM"]  # every 10 s: the fast loop's 5000 loops of 2 ms, none late
    assert (pm.TimeUS, pm.NLoop, pm.NLon, pm.MaxT) == (10_000_000, 5000, 0, 2000)


def test_xkf3_holds_the_gps_innovations_a_glitch_shows_in(tmp_path):
    sim = ground_sim(tmp_path, LOG_DISARMED=1)
    sim.run_for(5.0)
    sim.firmware.params.set("SIM_GPS1_GLTCH_X", 0.0001)  # 11.1 m north
    sim.run_for(0.5)
    sim.close()
    messages = read_log(tmp_path / "logs" / "00000001.BIN")
    xkf3 = [m for m in messages if m.get_type() == "XKF3"]
    assert len(xkf3) >= 50 and xkf3[-1].TimeUS == 5_500_000
    before = [m for m in xkf3 if m.TimeUS <= 5_000_000]
    assert max(abs(m.IPN) for m in before) < 1.0 and max(abs(m.IVN) for m in before) < 0.5
    # the first glitched fix: predicted minus measured (EKF3's sign), 11.1 m south of it
    first = next(m for m in xkf3 if m.TimeUS > 5_000_000 and abs(m.IPN) > 5.0)
    assert first.IPN == pytest.approx(-11.1, abs=0.6) and abs(first.IPE) < 0.6
    assert {(m.IVD, m.IPD, m.IMX, m.IYAW) for m in xkf3} == {(0.0, 0.0, 0, 0.0)}


def test_a_log_before_any_gps_time_is_stamped_zero(tmp_path):
    sim = ground_sim(tmp_path, LOG_DISARMED=1, SIM_GPS_DISABLE=1)
    sim.run_for(3.0)
    sim.close()
    c = counts(tmp_path / "logs" / "00000001.BIN")
    assert c["XKF1"] == 30 and not {"POS", "AHR2", "ORGN", "XKF3"} & set(c)
    (entry,) = LogStorage(tmp_path / "logs").entries()
    assert entry.time_utc == 0


def arm_disarm_twice(sim: InProcessSim) -> None:
    fw = sim.firmware
    sim.run_for(5.0)
    assert fw.set_mode(Mode.GUIDED).result == 0
    for _ in range(2):
        assert fw.arm().result == 0, fw.statustexts()
        sim.run_for(1.0)
        assert fw.disarm().result == 0
        sim.run_for(1.0)
    sim.close()


@pytest.mark.parametrize("rotate", [0, 1])
def test_a_log_starts_at_arming_and_dsrmrot_starts_one_per_arming(tmp_path, rotate):
    sim = ground_sim(tmp_path, LOG_FILE_DSRMROT=rotate)
    arm_disarm_twice(sim)
    files = sorted(p.name for p in (tmp_path / "logs").glob("*.BIN"))
    assert files == (["00000001.BIN", "00000002.BIN"] if rotate else ["00000001.BIN"])
    assert (tmp_path / "logs" / "LASTLOG.TXT").read_text().strip() == str(len(files))
    events = [m.Id for p in files for m in read_log(tmp_path / "logs" / p)
              if m.get_type() == "EV"]
    assert events == [10, 11, 10, 11]  # ARMED, DISARMED, twice
    arms = [(m.ArmState, m.ArmChecks, m.Forced, m.Method)
            for p in files for m in read_log(tmp_path / "logs" / p) if m.get_type() == "ARM"]
    assert arms == [(1, 1, 0, 1), (0, 1, 0, 1)] * 2  # ARMING_CHECK 1, by MAVLink
    first = read_log(tmp_path / "logs" / files[0])
    att = [m.TimeUS for m in first if m.get_type() == "ATT"]
    # periodic messages only while armed: 10 per armed second, none in the disarmed second
    assert len(att) == (10 if rotate else 20)
    assert att[0] > 5_000_000
    texts = [m.Message for m in first if m.get_type() == "MSG"]
    assert "Arming motors" in texts and "Disarming motors" in texts


# -- download over MAVLink ---------------------------------------------------------------


class Gcs:
    """A pymavlink client on the in-process vehicle's TCP link, read between exchanges."""

    def __init__(self, sim: InProcessSim, link: TcpServerLink) -> None:
        self.sim = sim
        port = link.local_address[1]
        self.conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="ardupilotmega")

    def collect(self, kind: str, done, sim_timeout_s: float = 30.0) -> list:
        """Messages of ``kind`` until ``done(messages)`` (exchanging the vehicle)."""
        got: list = []
        end = self.sim.t_us + round(sim_timeout_s * 1e6)
        while self.sim.t_us < end:
            self.sim.loop.exchange()
            while (m := self.conn.recv_msg()) is not None:
                if m.get_type() == kind:
                    got.append(m)
            if got and done(got):
                return got
        raise AssertionError(f"{kind}: only {len(got)} within {sim_timeout_s} s simulated")

    def close(self) -> None:
        self.conn.close()


def serve_and_connect(tmp_path: Path, **params: float) -> tuple[InProcessSim, Gcs]:
    store = default_store()
    for name, value in params.items():
        store.set(name, value)
    link = TcpServerLink(("127.0.0.1", 0))
    sim = InProcessSim(params=store, mavlink_links=[link], dataflash_dir=tmp_path / "logs")
    return sim, Gcs(sim, link)


def download(gcs: Gcs, log_id: int, ofs: int = 0, count: int = 0xFFFFFFFF) -> bytes:
    gcs.conn.mav.log_request_data_send(1, 1, log_id, ofs, count)
    packets = gcs.collect("LOG_DATA", lambda ms: ms[-1].count < 90 or sum(
        m.count for m in ms) >= count)
    gcs.conn.mav.log_request_end_send(1, 1)
    assert [p.ofs for p in packets] == list(range(ofs, ofs + 90 * len(packets), 90))
    return b"".join(bytes(p.data[:p.count]) for p in packets)


def test_pymavlink_lists_and_downloads_the_log_byte_for_byte(tmp_path):
    sim, gcs = serve_and_connect(tmp_path, LOG_DISARMED=1)
    try:
        sim.run_for(3.0)
        sim.firmware.params.set("LOG_DISARMED", 0)  # the log stops growing
        gcs.conn.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        entries = gcs.collect("LOG_ENTRY", lambda ms: len(ms) >= ms[0].num_logs)
        path = tmp_path / "logs" / "00000001.BIN"
        assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in entries] == [
            (1, 1, 1, path.stat().st_size)]
        # stamped with the GPS time of its last write (3 s after the log epoch), as a board
        # whose clock the GPS set
        assert TLOG_EPOCH_S + 2 <= entries[0].time_utc <= TLOG_EPOCH_S + 4
        data = download(gcs, 1)
        print(f"downloaded {len(data)} bytes in {len(data) // 90 + 1} LOG_DATA")
        assert len(data) > 20_000
        assert data == path.read_bytes()
        assert download(gcs, 1, ofs=1000, count=500) == path.read_bytes()[1000:1500]
        assert sim.server.stats["handler_error"] == 0
    finally:
        gcs.close()
        sim.close()


def test_erase_unknown_id_and_armed_refusal(tmp_path):
    sim, gcs = serve_and_connect(tmp_path)
    try:
        gcs.conn.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        (entry,) = gcs.collect("LOG_ENTRY", lambda ms: True)
        assert (entry.id, entry.num_logs, entry.size) == (0, 0, 0)  # no logs yet
        fw = sim.firmware
        sim.run_for(5.0)
        assert fw.set_mode(Mode.GUIDED).result == 0 and fw.arm().result == 0
        gcs.conn.mav.log_request_list_send(1, 1, 0, 0xFFFF)
        texts = gcs.collect("STATUSTEXT", lambda ms: any(
            m.text == "Disarm for log download" for m in ms))
        assert texts and sim.server.stats["log_request_armed"] == 1
        assert fw.disarm().result == 0
        gcs.conn.mav.log_request_data_send(1, 1, 7, 0, 90)  # no log 7: nothing sent
        sim.run_for(0.1)
        assert sim.server.stats["log_unknown_id"] == 1
        gcs.conn.mav.log_erase_send(1, 1)
        sim.run_for(0.1)
        assert not list((tmp_path / "logs").glob("*.BIN"))
        assert sim.server.stats["handler_error"] == 0
    finally:
        gcs.close()
        sim.close()


# -- a flight: the log against the truth and the telemetry -------------------------------


def nearest(rows: list[tuple[float, ...]], t: float) -> tuple[float, ...]:
    """The row of a 10 ms-spaced table nearest to time t [s]."""
    index = min(len(rows) - 1, max(0, round(t / 0.01)))
    return rows[index]


@pytest.mark.slow
def test_flight_log_agrees_with_truth_and_telemetry(tmp_path):
    result = fly(load_scenario(EXAMPLES / "hover_land.toml"), log_dir=tmp_path, pace=None)
    assert result.ok, result.results
    messages = read_log(tmp_path / "logs" / "00000001.BIN")
    with open(tmp_path / "truth.csv", newline="") as handle:
        reader = csv.reader(handle)
        header = next(reader)
        rows = [tuple(float(v) for v in row) for row in reader]
    col = {name: i for i, name in enumerate(header)}
    z0 = rows[0][col["z"]]
    worst: dict[str, float] = Counter()
    for m in messages:
        kind = m.get_type()
        if kind not in ("ATT", "CTUN", "GPS", "XKF1", "POS", "AHR2"):
            continue
        truth = nearest(rows, m.TimeUS * 1e-6)
        roll, pitch, yaw = (math.degrees(a) for a in euler_paper_to_ned(
            truth[col["phi"]], truth[col["theta"]], truth[col["psi"]]))
        if kind == "ATT":
            worst["roll"] = max(worst["roll"], abs(m.Roll - roll))
            worst["pitch"] = max(worst["pitch"], abs(m.Pitch - pitch))
            worst["yaw"] = max(worst["yaw"], abs((m.Yaw - yaw + 180.0) % 360.0 - 180.0))
        elif kind == "CTUN":
            worst["alt"] = max(worst["alt"], abs(m.Alt - (truth[col["z"]] - z0)))
        elif kind == "XKF1":
            worst["xkf_pd"] = max(worst["xkf_pd"], abs(-m.PD - (truth[col["z"]] - z0)))
        elif kind == "POS":
            worst["pos_alt"] = max(worst["pos_alt"], abs(m.RelHomeAlt - (truth[col["z"]] - z0)))
        elif kind == "AHR2":
            worst["ahr2_roll"] = max(worst["ahr2_roll"], abs(m.Roll - roll))
    print({k: round(v, 3) for k, v in worst.items()})
    assert worst["roll"] < 1.5 and worst["pitch"] < 1.5 and worst["yaw"] < 3.0
    assert worst["alt"] < 0.5 and worst["xkf_pd"] < 0.5
    assert worst["pos_alt"] < 0.5 and worst["ahr2_roll"] < 1.5
    c = Counter(m.get_type() for m in messages)
    assert c["PSCN"] > 50 and c["CTUN"] > 150  # GUIDED and LAND hold a position
    modes = [m.ModeNum for m in messages if m.get_type() == "MODE"]
    assert modes == [int(Mode.GUIDED), int(Mode.LAND)]
    events = [m.Id for m in messages if m.get_type() == "EV"]
    assert events[0] == 10 and 28 in events and 18 in events and events[-1] == 11
    arms = [(m.ArmState, m.Method) for m in messages if m.get_type() == "ARM"]
    assert arms == [(1, 1), (0, 13)]  # armed by MAVLink, disarmed by the land detector

    # the telemetry of the same flight (flight.tlog, stamped with simulated time)
    tlog = mavutil.mavlink_connection(str(tmp_path / "flight.tlog"))
    attitude: dict[int, float] = {}
    volts: list[tuple[float, float]] = []
    while (t := tlog.recv_match(type=["ATTITUDE", "SYS_STATUS"])) is not None:
        if t.get_type() == "ATTITUDE":
            attitude[t.time_boot_ms] = math.degrees(t.roll)
        else:
            volts.append((t._timestamp - TLOG_EPOCH_US * 1e-6, t.voltage_battery / 1000.0))
    matched = volts_matched = 0
    for m in messages:
        if m.get_type() == "ATT":
            ms = m.TimeUS // 1000
            near_ms = min(attitude, key=lambda k: abs(k - ms))
            if abs(near_ms - ms) <= 20:  # ATTITUDE streams at 25 Hz, 4 ms after ATT's ticks
                assert m.Roll == pytest.approx(attitude[near_ms], abs=0.5)
                matched += 1
        elif m.get_type() == "BAT" and volts:
            t_s = m.TimeUS * 1e-6
            near = min(volts, key=lambda tv: abs(tv[0] - t_s))
            if abs(near[0] - t_s) < 0.0025:  # sent in the same 2 ms tick
                assert m.Volt == pytest.approx(near[1], abs=0.002)  # SYS_STATUS: mV
                volts_matched += 1
    print(f"ATT = ATTITUDE at {matched} times, BAT = SYS_STATUS at {volts_matched}")
    assert matched > 20 and volts_matched > 10


# -- a log that cannot be written ----------------------------------------------------------


def test_a_log_directory_that_cannot_be_made_is_reported_and_the_vehicle_flies_on(tmp_path):
    blocker = tmp_path / "not-a-dir"
    blocker.write_text("a file where the log directory should be")
    sim = InProcessSim(dataflash_dir=blocker / "logs")
    fw = sim.firmware
    sim.run_for(5.0)
    assert fw.set_mode(Mode.GUIDED).result == 0
    fw.statustexts()
    assert fw.arm().result == 0 and fw.arming.armed
    texts = [text for _, text in fw.statustexts()]
    assert any(t.startswith("Logging failed: ") and "not-a-dir" in t for t in texts), texts
    sim.run_for(1.0)
    assert fw.disarm().result == 0
    sim.close()


def test_firmware_emul_names_a_bad_dataflash_dir(tmp_path):
    import subprocess
    import sys

    blocker = tmp_path / "file"
    blocker.write_text("x")
    done = subprocess.run([sys.executable, "-m", "firmware_emul", "--dataflash-dir",
                           str(blocker), "--connect-timeout", "1"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and "firmware-emul: error:" in done.stderr
    assert str(blocker) in done.stderr


def test_arming_ends_a_download_so_the_flight_is_logged(tmp_path):
    sim, gcs = serve_and_connect(tmp_path, LOG_DISARMED=1)
    try:
        fw = sim.firmware
        sim.run_for(5.0)
        gcs.conn.mav.log_request_data_send(1, 1, 1, 0, 0xFFFFFFFF)
        gcs.collect("LOG_DATA", lambda ms: True)  # the download is under way
        assert fw.logger.transfer_active
        assert fw.set_mode(Mode.GUIDED).result == 0 and fw.arm().result == 0
        armed_us = sim.t_us
        sim.run_for(1.0)
        assert not fw.logger.transfer_active
        assert fw.disarm().result == 0
    finally:
        gcs.close()
        sim.close()
    att = [m.TimeUS for m in read_log(tmp_path / "logs" / "00000001.BIN")
           if m.get_type() == "ATT" and m.TimeUS > armed_us]
    assert len(att) >= 9
