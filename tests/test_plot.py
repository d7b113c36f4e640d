"""gcs plot: reading truth.csv (errors name file and row), the frames of the angles, and the
pictures (with matplotlib, an optional extra: skipped without it)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import pytest

from gcs_tools import plot
from sitl.physics.process import TRUTH_COLUMNS


def write_truth(path, rows: int = 50, phi=lambda t: 0.1 * t, theta=lambda t: 0.2,
                psi=lambda t: 0.3) -> None:
    path.mkdir(parents=True, exist_ok=True)
    lines = [",".join(TRUTH_COLUMNS)]
    for i in range(rows):
        t = i * 0.01
        values = {c: 0.0 for c in TRUTH_COLUMNS}
        values.update(t=t, z=1.0 + t, phi=phi(t), theta=theta(t), psi=psi(t),
                      w1=21.0, w2=22.0, w3=23.0, w4=24.0)
        lines.append(",".join(repr(values[c]) for c in TRUTH_COLUMNS))
    (path / "truth.csv").write_text("\n".join(lines) + "\n")


def test_read_truth_columns_window_and_label(tmp_path):
    write_truth(tmp_path / "run1")
    log = plot.read_truth(tmp_path / "run1", window=(0.1, 0.2))
    assert log.label == "run1"
    assert log.t[0] == pytest.approx(0.1) and log.t[-1] == pytest.approx(0.2) and len(log.t) == 11
    assert log.rotors[3][0] == 24.0 and log.z[0] == pytest.approx(1.1)


def test_angles_mavlink_and_paper_frames(tmp_path):
    write_truth(tmp_path / "r", rows=2)
    log = plot.read_truth(tmp_path / "r")
    (names, unit), (roll, pitch, yaw) = plot.angles(log, paper=False)
    assert unit == "deg" and roll[1] == pytest.approx(math.degrees(0.001))
    assert pitch[0] == pytest.approx(-math.degrees(0.2))  # theta_NED = -theta (FLU -> FRD)
    assert yaw[0] == pytest.approx(-math.degrees(0.3))
    (_, unit), (phi, theta, psi) = plot.angles(log, paper=True)
    assert unit == "rad" and theta[0] == 0.2 and psi[0] == 0.3


@pytest.mark.parametrize("text, fragment", [
    ("", "empty file"),
    ("t,x,y\n0,1,2\n", "missing column(s) z, phi"),
    (",".join(TRUTH_COLUMNS) + "\n0,1\n", ":2: not a row of numbers"),
    (",".join(TRUTH_COLUMNS) + "\n" + ",".join(["nan"] * len(TRUTH_COLUMNS)) + "\n",
     ":2: a value is not finite"),
    (",".join(TRUTH_COLUMNS) + "\n", "no rows"),
])
def test_bad_truth_files_name_the_problem(tmp_path, text, fragment):
    (tmp_path / "truth.csv").write_text(text)
    with pytest.raises(ValueError) as info:
        plot.read_truth(tmp_path)
    assert fragment in str(info.value) and "truth.csv" in str(info.value)
    with pytest.raises(ValueError, match="cannot read"):
        plot.read_truth(tmp_path / "nowhere")


def run(argv):
    parser = argparse.ArgumentParser()
    plot.register(parser.add_subparsers())
    args = parser.parse_args(["plot", *argv])
    return args.run(args)


def test_bad_arguments(tmp_path):
    write_truth(tmp_path / "a")
    with pytest.raises(ValueError, match="one or two"):
        run([str(tmp_path / "a")] * 3 + ["-o", str(tmp_path / "x.png")])
    with pytest.raises(ValueError, match="one name per LOG_DIR"):
        run([str(tmp_path / "a"), "--labels", "x,y", "-o", str(tmp_path / "x.png")])
    with pytest.raises(SystemExit):
        run([str(tmp_path / "a"), "--window", "2,1", "-o", str(tmp_path / "x.png")])


def test_pictures_of_one_and_two_runs(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    write_truth(tmp_path / "with", rows=300)
    write_truth(tmp_path / "wge", rows=300, phi=lambda t: 0.1 * t + 0.01 * math.sin(9 * t))
    one, two = tmp_path / "one.png", tmp_path / "two.png"
    assert run([str(tmp_path / "with"), "-o", str(one)]) == 0
    assert run([str(tmp_path / "with"), str(tmp_path / "wge"), "--paper", "--labels",
                "complete,WGE", "-o", str(two)]) == 0
    for picture in (one, two):
        assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert picture.stat().st_size > 20_000
    assert "wrote" in capsys.readouterr().out


def ground_bin(tmp_path) -> Path:
    """A 2 s onboard log of a vehicle on the ground (LOG_DISARMED: logged from boot)."""
    from firmware_emul.vehicle.param_defs import default_store
    from sitl.simulation import InProcessSim

    params = default_store()
    params.set("LOG_DISARMED", 1)
    sim = InProcessSim(params=params, dataflash_dir=tmp_path / "logs")
    sim.run_for(2.0)
    sim.close()
    return tmp_path / "logs" / "00000001.BIN"


def test_onboard_bin_gives_the_series(tmp_path):
    log = plot.read_log(ground_bin(tmp_path))
    assert log.label == "00000001"
    assert log.t == pytest.approx([0.1 * k for k in range(1, 21)])  # CTUN at 10 Hz
    assert all(abs(a) < 0.05 for a in log.euler[0] + log.euler[1])  # level [rad]
    assert all(w == 0.0 for rotor in log.rotors for w in rotor)  # disarmed: PWM 1000
    assert all(abs(z) < 0.5 for z in log.z)
    windowed = plot.read_log(tmp_path / "logs" / "00000001.BIN", window=(0.5, 1.0))
    assert windowed.t[0] == pytest.approx(0.5) and windowed.t[-1] == pytest.approx(1.0)


def test_bad_bin_names_the_file(tmp_path):
    bad = tmp_path / "junk.BIN"
    bad.write_bytes(b"\xa3\x95\x80" + bytes(200))
    with pytest.raises(ValueError, match="junk.BIN"):
        plot.read_log(bad)


def test_picture_of_an_onboard_log_beside_a_truth_log(tmp_path):
    pytest.importorskip("matplotlib")
    write_truth(tmp_path / "truth", rows=300)
    out = tmp_path / "both.png"
    assert run([str(ground_bin(tmp_path)), str(tmp_path / "truth"), "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_an_unwritable_output_is_refused_before_reading_the_logs(tmp_path, capsys):
    (tmp_path / "a-file").write_text("")
    bad = tmp_path / "a-file" / "x.png"
    with pytest.raises(SystemExit) as caught:  # at parsing: the (absent) log is never read
        run([str(tmp_path / "no-such-log"), "-o", str(bad)])
    assert caught.value.code == 2
    assert f"cannot write '{bad}': '{bad.parent}' is not a folder" in capsys.readouterr().err
