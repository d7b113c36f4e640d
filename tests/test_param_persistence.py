"""Parameters that stay: the instance's store file (read, record, erase, atomic writes, a
corrupt file), the boot order (defaults, store, --params), PARAM_SET / PREFLIGHT_STORAGE /
reboot over MAVLink, and real restarts of `sitl` in a temporary working directory."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from firmware_emul.firmware import Firmware
from firmware_emul.vehicle.param_defs import default_store
from firmware_emul.vehicle.param_storage import ParamSources, ParamStorage, store_path
from firmware_emul.vehicle.params import ParamError
from gcs_tools.pytest_plugin import free_instance
from tests.mavlink_vehicle_double import Rig

FIRST_INSTANCE = 55


def test_store_path_is_per_instance_in_the_directory(tmp_path: Path) -> None:
    assert store_path(3, tmp_path) == tmp_path / "params-instance3.parm"
    assert store_path(0) == Path("params-instance0.parm")


def test_record_writes_a_readable_sorted_file_and_read_gets_it_back(tmp_path: Path) -> None:
    path = tmp_path / "params-instance0.parm"
    storage = ParamStorage(path)
    storage.record("WPNAV_SPEED", 321.0)
    storage.record("DISARM_DELAY", 60)
    lines = [line for line in path.read_text().splitlines() if not line.startswith("#")]
    assert lines == ["DISARM_DELAY,60", "WPNAV_SPEED,321.0"]
    assert not (tmp_path / "params-instance0.parm.tmp").exists()
    again = ParamStorage(path)
    assert again.read(default_store()) == []
    assert again.stored == {"DISARM_DELAY": 60, "WPNAV_SPEED": 321.0}
    assert isinstance(again.stored["DISARM_DELAY"], int)


def test_an_absent_store_stores_nothing_and_writes_nothing(tmp_path: Path) -> None:
    storage = ParamStorage(tmp_path / "none.parm")
    assert storage.read(default_store()) == [] and storage.stored == {}
    assert not (tmp_path / "none.parm").exists()


def test_erase_leaves_an_empty_store(tmp_path: Path) -> None:
    path = tmp_path / "p.parm"
    storage = ParamStorage(path)
    storage.record("RTL_ALT", 2500)
    storage.erase()
    assert ParamStorage(path).read(default_store()) == []
    assert [line for line in path.read_text().splitlines() if not line.startswith("#")] == []


@pytest.mark.parametrize("text, line, problem", [
    ("RTL_ALT,2500\nWPNAV_SPEED,fast\n", 2, "WPNAV_SPEED: value is not a number: 'fast'"),
    ("RTL_ALT,2500\nANGLE_MAX,99999\n", 2, "ANGLE_MAX: 99999.0 out of range [1000, 8000]"),
    ("\x00\x00garbage\n", 1, "expected NAME,VALUE or NAME VALUE"),
])
def test_a_corrupt_store_is_one_line_naming_file_and_line_and_is_kept(
        tmp_path: Path, text: str, line: int, problem: str) -> None:
    path = tmp_path / "params-instance0.parm"
    path.write_text(text)
    with pytest.raises(ParamError) as err:
        ParamStorage(path).read(default_store())
    message = str(err.value)
    assert "\n" not in message
    assert f"{path}:{line}: {problem}" in message and "--wipe" in message
    assert path.read_text() == text


def test_unknown_stored_names_are_skipped_with_a_warning(tmp_path: Path) -> None:
    path = tmp_path / "p.parm"
    path.write_text("EK3_ENABLE,1\nRTL_ALT,2500\n")
    storage = ParamStorage(path)
    warnings = storage.read(default_store())
    assert warnings == [f"parameter store {path}: unknown parameter 'EK3_ENABLE' skipped"]
    assert storage.stored == {"RTL_ALT": 2500}


def test_boot_order_is_defaults_then_store_then_params_file(tmp_path: Path) -> None:
    storage = ParamStorage(tmp_path / "store.parm")
    storage.record("RTL_ALT", 2500)
    storage.record("WPNAV_SPEED", 321.0)
    override = tmp_path / "over.parm"
    override.write_text("WPNAV_SPEED 700\n")
    params = default_store()
    params.set("LAND_SPEED", 80)  # in memory only: a boot starts from the defaults
    ParamSources(storage, override).apply(params)
    assert params.get("RTL_ALT") == 2500 and params.get("WPNAV_SPEED") == 700.0
    assert params.get("LAND_SPEED") == 50
    assert storage.stored["WPNAV_SPEED"] == 321.0  # the file's value is not stored


def test_a_bad_params_file_changes_nothing(tmp_path: Path) -> None:
    bad = tmp_path / "bad.parm"
    bad.write_text("RTL_ALT,2500\nDISARM_DELAY,500\nFOO,1\n")
    params = default_store()
    with pytest.raises(ParamError) as err:
        ParamSources(None, bad).apply(params)
    assert "\n" not in str(err.value)
    assert f"{bad}:2: DISARM_DELAY: 500.0 out of range [0, 127]" in str(err.value)
    assert f"{bad}:3: unknown parameter 'FOO'" in str(err.value)
    assert params.get("RTL_ALT") == 1500


# --- over MAVLink ----------------------------------------------------------------------------


@pytest.fixture
def stored_rig(tmp_path: Path) -> Iterator[Rig]:
    rig = Rig(param_storage=ParamStorage(tmp_path / "params-instance0.parm"))
    rig.connect()
    yield rig
    rig.close()


def _ack(rig: Rig, command: int):
    return rig.run_until(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                         max_ticks=5)[0]


def _texts(rig: Rig) -> list[str]:
    return [m.text for m in rig.received if m.get_type() == "STATUSTEXT"]


def test_param_set_is_stored_at_once_and_a_refused_one_is_not(stored_rig: Rig,
                                                              tmp_path: Path) -> None:
    rig = stored_rig
    rig.gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 321.0, 9)
    rig.run_until(lambda m: m.get_type() == "PARAM_VALUE", max_ticks=3)
    rig.gcs.mav.param_set_send(1, 1, b"DISARM_DELAY", 500.0, 6)  # range 0..127
    rig.run_until(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "DISARM_DELAY",
                  max_ticks=3)
    stored = ParamStorage(tmp_path / "params-instance0.parm")
    stored.read(default_store())
    assert stored.stored == {"WPNAV_SPEED": 321.0}


def test_a_store_that_cannot_be_written_is_reported_and_the_value_stays(tmp_path: Path) -> None:
    rig = Rig(param_storage=ParamStorage(tmp_path / "no-such-dir" / "p.parm"))
    rig.connect()
    try:
        rig.gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 321.0, 9)
        got = rig.run_until(lambda m: m.get_type() == "PARAM_VALUE", max_ticks=3)[0]
        assert got.param_value == 321.0 and rig.params.get("WPNAV_SPEED") == 321.0
        assert rig.server.stats["param_store_failed"] == 1
        assert any(t.startswith("Param WPNAV_SPEED not stored") for t in _texts(rig))
    finally:
        rig.close()


def test_preflight_storage_reset_erases_the_store_as_ardupilot(stored_rig: Rig,
                                                               tmp_path: Path) -> None:
    rig = stored_rig
    rig.gcs.mav.param_set_send(1, 1, b"WPNAV_SPEED", 321.0, 9)
    rig.run_until(lambda m: m.get_type() == "PARAM_VALUE", max_ticks=3)
    rig.gcs.mav.command_long_send(1, 1, 245, 0, 2, 0, 0, 0, 0, 0, 0)
    assert _ack(rig, 245).result == 0
    assert "All parameters reset, reboot board" in _texts(rig)
    assert rig.params.get("WPNAV_SPEED") == 321.0  # until the reboot, as on ArduPilot
    stored = ParamStorage(tmp_path / "params-instance0.parm")
    stored.read(default_store())
    assert stored.stored == {}
    for action in (0, 1):  # read / write: refused (every PARAM_SET is stored already)
        rig.gcs.mav.command_long_send(1, 1, 245, 0, action, 0, 0, 0, 0, 0, 0)
        assert _ack(rig, 245).result == 2


def test_preflight_storage_without_a_store_fails() -> None:
    rig = Rig()
    rig.connect()
    try:
        rig.gcs.mav.command_long_send(1, 1, 245, 0, 2, 0, 0, 0, 0, 0, 0)
        assert _ack(rig, 245).result == 4
    finally:
        rig.close()


def test_reboot_reloads_the_parameters_from_their_sources(tmp_path: Path) -> None:
    storage = ParamStorage(tmp_path / "p.parm")
    storage.record("RTL_ALT", 2500)
    sources = ParamSources(storage, None)
    params = default_store()
    sources.apply(params)
    firmware = Firmware(params, sysid=9, param_sources=sources)
    firmware.params.set("WPNAV_SPEED", 321.0)  # set in memory only, not stored
    assert firmware.reboot().ok
    assert firmware.params.get("WPNAV_SPEED") == 500.0
    assert firmware.params.get("RTL_ALT") == 2500 and firmware.sysid == 9
    storage.erase()
    assert firmware.reboot().ok and firmware.params.get("RTL_ALT") == 1500
    (tmp_path / "p.parm").write_text("RTL_ALT,oops\n")
    outcome = firmware.reboot()
    assert outcome.result == 4 and "p.parm:1" in outcome.reason


# --- real restarts of `sitl` ------------------------------------------------------------------


def _sitl(cwd: Path, instance: int, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "sitl", "--instance", str(instance),
                             "--speedup", "5", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _connect(instance: int):
    from gcs_tools.client.dialect import mavutil

    m = mavutil.mavlink_connection(f"tcp:127.0.0.1:{5760 + 10 * instance}", source_system=255,
                                   source_component=190, autoreconnect=False)
    assert m.wait_heartbeat(timeout=60) is not None
    return m


def _read(m, name: str) -> float:
    m.mav.param_request_read_send(m.target_system, 1, name.encode(), -1)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        v = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if v is not None and v.param_id == name:
            return v.param_value
    raise AssertionError(f"no PARAM_VALUE for {name}")


def _set(m, name: str, value: float) -> None:
    m.mav.param_set_send(m.target_system, 1, name.encode(), value, 9)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # the echo is sent after the store is written
        v = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=1)
        if v is not None and v.param_id == name:
            assert v.param_value == pytest.approx(value)
            return
    raise AssertionError(f"no PARAM_VALUE echo for {name}")


def _wait_ready(proc: subprocess.Popen) -> None:
    line = proc.stdout.readline()
    assert line.startswith("READY"), line


def _stop(proc: subprocess.Popen) -> str:
    proc.send_signal(2)  # Ctrl-C
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    return out


@pytest.mark.slow
def test_parameters_survive_a_restart_params_override_and_wipe(tmp_path: Path) -> None:
    instance = free_instance(FIRST_INSTANCE)
    override = tmp_path / "override.parm"
    override.write_text("DISARM_DELAY 60\n")
    proc = _sitl(tmp_path, instance)
    try:
        _wait_ready(proc)
        m = _connect(instance)
        _set(m, "WPNAV_SPEED", 321.0)
        _set(m, "DISARM_DELAY", 20)
        m.close()
    finally:
        out = _stop(proc)
    assert "Traceback" not in out
    store = tmp_path / f"params-instance{instance}.parm"
    assert "WPNAV_SPEED,321.0\n" in store.read_text()

    proc = _sitl(tmp_path, instance, "--params", str(override))
    try:
        _wait_ready(proc)
        m = _connect(instance)
        assert _read(m, "WPNAV_SPEED") == 321.0  # stored
        assert _read(m, "DISARM_DELAY") == 60.0  # --params over the stored 20
        m.mav.command_long_send(m.target_system, 1, 245, 0, 2, 0, 0, 0, 0, 0, 0)
        m.mav.command_long_send(m.target_system, 1, 246, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = m.recv_match(type="COMMAND_ACK", condition="COMMAND_ACK.command==246",
                           blocking=True, timeout=30)
        assert ack is not None and ack.result == 0
        assert _read(m, "WPNAV_SPEED") == 500.0  # the store was reset, then rebooted
        assert _read(m, "DISARM_DELAY") == 60.0  # the file applies at every boot
        _set(m, "RTL_ALT", 2500)
        m.close()
    finally:
        _stop(proc)

    proc = _sitl(tmp_path, instance, "--wipe")
    try:
        _wait_ready(proc)
        m = _connect(instance)
        assert _read(m, "RTL_ALT") == 1500.0
        m.close()
    finally:
        _stop(proc)
    assert "RTL_ALT" not in store.read_text()


def _one_line_exit_2(done: subprocess.CompletedProcess) -> str:
    assert done.returncode == 2, done.stdout + done.stderr
    assert done.stdout == "" and done.stderr.count("\n") == 1, done.stderr
    return done.stderr


def test_a_corrupt_store_stops_sitl_in_one_line_and_the_file_stays(tmp_path: Path) -> None:
    instance = free_instance(FIRST_INSTANCE)
    store = tmp_path / f"params-instance{instance}.parm"
    store.write_text("RTL_ALT,2500\nWPNAV_SPEED,\x7f\x7f\n")
    before = store.read_bytes()
    done = subprocess.run([sys.executable, "-m", "sitl", "--instance", str(instance)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    err = _one_line_exit_2(done)
    assert err.startswith(f"sitl: error: parameter store params-instance{instance}.parm:2: ")
    assert "--wipe" in err
    assert store.read_bytes() == before


def test_a_bad_params_file_is_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.parm"
    bad.write_text("DISARM_DELAY 500\nFOO 1\n")
    done = subprocess.run([sys.executable, "-m", "sitl", "--instance",
                           str(free_instance(FIRST_INSTANCE)), "--params", str(bad)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    err = _one_line_exit_2(done)
    assert f"{bad}:1: DISARM_DELAY: 500.0 out of range [0, 127]" in err
    assert f"{bad}:2: unknown parameter 'FOO'" in err


def test_a_taken_instance_is_one_line_suggesting_a_free_one(tmp_path: Path) -> None:
    import socket

    instance = free_instance(FIRST_INSTANCE)
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as holder:
        holder.bind(("127.0.0.1", 5760 + 10 * instance))
        holder.listen()
        done = subprocess.run([sys.executable, "-m", "sitl", "--instance", str(instance)],
                              cwd=tmp_path, capture_output=True, text=True, timeout=60)
    err = _one_line_exit_2(done)
    assert f"instance {instance} is in use (TCP 127.0.0.1:{5760 + 10 * instance}" in err
    assert "--instance " in err
