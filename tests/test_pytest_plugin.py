"""The pytest11 plugin: the sitl_vehicle fixture starts a real `sitl` vehicle on a free
instance, yields its URLs and a pymavlink connection, stops it, keeps its logs only on failure;
`gcs fly --connect` flies it (wall time: its deadlines only bound a hang, as a loaded machine may
run the vehicle slower than real time)."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from gcs_tools.pytest_plugin import _free, free_instance
from gcs_tools.runner import PASS, fly
from gcs_tools.scenario import parse_scenario

pytest_plugins = ["pytester"]


def test_the_plugin_is_registered_by_its_entry_point(pytestconfig):
    assert pytestconfig.pluginmanager.has_plugin("sitl")


def test_free_instance_skips_a_busy_port():
    first = free_instance(200)
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 5760 + 10 * first))
        assert not _free(first)
        assert free_instance(first) > first


@pytest.mark.sitl_vehicle(speedup=4, seed=2)
def test_sitl_vehicle_is_up_and_gcs_fly_connect_flies_it(sitl_vehicle):
    assert sitl_vehicle.instance >= 20 and sitl_vehicle.sysid == 1 + sitl_vehicle.instance
    assert sitl_vehicle.tcp_url == f"tcp:127.0.0.1:{5760 + 10 * sitl_vehicle.instance}"
    hb = sitl_vehicle.mav.recv_match(type="HEARTBEAT", blocking=True, timeout=30)
    assert hb is not None and hb.get_srcSystem() == sitl_vehicle.sysid and hb.autopilot == 3
    scenario = parse_scenario("""
[[step]]
mode = "GUIDED"
[[step]]
expect = "mode"
equals = "GUIDED"
within = 30
[[step]]
expect = "armed"
equals = false
""")
    flight = fly(scenario, connect=sitl_vehicle.tcp_url, log_dir=sitl_vehicle.log_dir / "gcs")
    assert [r.outcome for r in flight.results] == [PASS] * 3, flight.results
    assert (sitl_vehicle.log_dir / "gcs" / "flight.tlog").stat().st_size > 0
    assert sitl_vehicle.process.poll() is None


def test_logs_kept_only_for_a_failing_test(pytester):
    pytester.makepyfile("""
        import pytest

        @pytest.mark.sitl_vehicle(speedup="max")
        def test_fails(sitl_vehicle):
            assert sitl_vehicle.mav is not None
            assert False, "on purpose"

        @pytest.mark.sitl_vehicle(speedup="max")
        def test_passes(sitl_vehicle):
            print("LOGDIR", sitl_vehicle.log_dir)
            assert (sitl_vehicle.log_dir / "sitl.out").is_file()
    """)
    result = pytester.runpytest("-s", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, failed=1)
    text = result.stdout.str() + result.stderr.str()
    assert "vehicle logs kept in" in text
    kept = [line.split("kept in ", 1)[1].strip() for line in text.splitlines()
            if "logs of the failed test kept in" in line]
    assert kept, text
    assert (Path(kept[0]) / "truth.csv").is_file()
    passed_dir = [line.split("LOGDIR ", 1)[1].split()[0] for line in text.splitlines()
                  if "LOGDIR " in line]
    assert passed_dir and not Path(passed_dir[0]).exists()


def test_unknown_marker_option_is_an_error(pytester):
    pytester.makepyfile("""
        import pytest

        @pytest.mark.sitl_vehicle(sped=2)
        def test_x(sitl_vehicle):
            pass
    """)
    result = pytester.runpytest("-p", "no:cacheprovider")
    result.assert_outcomes(errors=1)
    result.stdout.fnmatch_lines(["*unknown option(s) sped*"])
