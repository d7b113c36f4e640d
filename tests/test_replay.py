"""`sitl replay`: the command as a user runs it, its output format and its input errors."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import pytest

from sitl.cli import main
from sitl.physics.dynamics import make_model
from sitl.physics.params import PAPER
from sitl.physics.replay import OUTPUT_COLUMNS

W = PAPER.hover_rotor_speed


def write(path, text):
    path.write_text(text)
    return str(path)


def read_states(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    return rows[0], [[float(v) for v in r] for r in rows[1:]]


def test_hover_schedule_stays_at_origin(tmp_path):
    src = write(tmp_path / "m.csv", f"t,w1,w2,w3,w4\n0,{W},{W},{W},{W}\n1,{W},{W},{W},{W}\n"
                f"2,{W},{W},{W},{W}\n")
    out = tmp_path / "s.csv"
    assert main([ "replay", src, "--out", str(out)]) == 0
    header, rows = read_states(out)
    assert tuple(header) == OUTPUT_COLUMNS
    assert [r[0] for r in rows] == [0.0, 1.0, 2.0]
    for r in rows:
        assert all(abs(v) < 1e-9 for v in r[1:])


def test_output_matches_the_model_stepped_by_hand(tmp_path):
    # Zero-order hold: row speeds act from the row's time to the next row's time; an interval
    # that is not a multiple of dt ends with one shorter step.
    src = write(tmp_path / "m.csv", f"t,w1,w2,w3,w4\n0,{W},{W - 1},{W},{W + 1}\n"
                f"0.0105,{W + 1},{W},{W},{W}\n0.02,0,0,0,0\n")
    out = tmp_path / "s.csv"
    assert main(["replay", src, "--out", str(out)]) == 0
    _, rows = read_states(out)
    model = make_model("paper")
    s = model.initial_state()
    for _ in range(10):
        s = model.step(s, (W, W - 1, W, W + 1), 0.001)
    s = model.step(s, (W, W - 1, W, W + 1), 0.0005)
    assert rows[1][1:] == pytest.approx(list(s), rel=1e-12, abs=1e-15)
    for _ in range(9):
        s = model.step(s, (W + 1, W, W, W), 0.001)
    s = model.step(s, (W + 1, W, W, W), 0.0005)
    assert rows[2][1:] == pytest.approx(list(s), rel=1e-9, abs=1e-12)
    assert rows[2][7] > 0.0  # w4 > w2 rolled it positive


def test_variants_and_terms_change_the_trajectory(tmp_path):
    src = write(tmp_path / "m.csv", f"t,w1,w2,w3,w4\n0,{W},{W - 2},{W + 1},{W + 2}\n"
                f"2,{W},{W},{W},{W}\n")
    finals = {}
    for name, extra in {
        "paper": [],
        "rigid": ["--dynamics", "rigid-body"],
        "wge": ["--without", "euler-coupling-x"],
        "none": ["--without", "body-coriolis,rotor-coriolis", "--without", "rotor-gyro"],
    }.items():
        out = tmp_path / f"{name}.csv"
        assert main(["replay", src, "--out", str(out), *extra]) == 0
        finals[name] = read_states(out)[1][-1]
    assert finals["paper"] != finals["rigid"]
    assert finals["paper"] != finals["wge"]
    assert finals["paper"] != finals["none"]
    assert all(math.isfinite(v) for f in finals.values() for v in f)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty file"),
        ("t,w1,w2,w3\n0,1,1,1\n", "missing column(s) w4"),
        ("t,w1,w2,w4,w3\n0,1,1,1,1\n", "columns out of order"),
        ("t,w1,w2,w3,w4\n", "no data rows"),
        ("t,w1,w2,w3,w4\n0,1,1,1,1\n1,1,1,1\n", ":3: 4 columns, expected 5"),
        ("t,w1,w2,w3,w4\n0,1,1,1,1\n1,1,abc,1,1\n", ":3: column w2: 'abc' is not a number"),
        ("t,w1,w2,w3,w4\n0,1,1,1,1\n1,1,1,nan,1\n", ":3: column w3: nan is not finite"),
        ("t,w1,w2,w3,w4\n0,1,1,1,1\n0,1,1,1,1\n", ":3: time 0.0 does not increase"),
        ("t,w1,w2,w3,w4\n0,1,1,1,1\n1,1,1,1,-2\n", ":3: column w4: negative rotor speed -2.0"),
    ],
)
def test_bad_schedules_name_the_row_and_exit_2(tmp_path, capsys, text, message):
    src = write(tmp_path / "m.csv", text)
    out = tmp_path / "s.csv"
    assert main(["replay", src, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--without", "gyro"], "--without 'gyro': not a term of the paper model"),
        (["--dynamics", "rigid-body", "--without", "rotor-coriolis"],
         "not a term of the rigid-body model"),
        (["--dynamics", "blade-element"], "--dynamics 'blade-element'"),
    ],
)
def test_bad_flags_exit_2(tmp_path, capsys, args, message):
    src = write(tmp_path / "m.csv", "t,w1,w2,w3,w4\n0,1,1,1,1\n")
    assert main(["replay", src, "--out", str(tmp_path / "s.csv"), *args]) == 2
    assert message in capsys.readouterr().err


def test_missing_file(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "s.csv")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_console_script_runs_as_a_process(tmp_path):
    src = write(tmp_path / "m.csv", f"t,w1,w2,w3,w4\n0,{W},{W},{W},{W}\n0.5,0,0,0,0\n")
    out = tmp_path / "s.csv"
    done = subprocess.run(
        [sys.executable, "-m", "sitl", "replay", src, "--out", str(out)],
        capture_output=True, text=True, check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "replayed 2 rows" in done.stdout
    assert out.read_text().startswith(",".join(OUTPUT_COLUMNS) + "\n")


def test_demo_prints_a_table(capsys):
    assert main(["demo"]) == 0
    text = capsys.readouterr().out
    assert "22.157" in text
    assert text.count("\n") > 8


def test_with_additions_changes_the_flight(tmp_path, capsys):
    # Start on the ground at the origin: with ground contact a schedule below hover stays put,
    # the printed model alone falls through z = 0.
    src = write(tmp_path / "m.csv", "t,w1,w2,w3,w4\n0,15,15,15,15\n1,15,15,15,15\n")
    pure, grounded = tmp_path / "pure.csv", tmp_path / "ground.csv"
    assert main(["replay", src, "--out", str(pure)]) == 0
    assert main(["replay", src, "--out", str(grounded), "--with", "ground,motors"]) == 0
    assert read_states(pure)[1][-1][3] < -1.0
    assert read_states(grounded)[1][-1][3] == 0.0
    windy = tmp_path / "windy.csv"
    fast = write(tmp_path / "f.csv", f"t,w1,w2,w3,w4\n0,{W + 2},{W + 2},{W + 2},{W + 2}\n"
                 f"2,{W},{W},{W},{W}\n")
    assert main(["replay", fast, "--out", str(windy), "--with", "all", "--wind", "6,90",
                 "--turbulence", "light", "--seed", "4"]) == 0
    final = read_states(windy)[1][-1]
    assert final[2] > 0.0  # wind from the east pushes it west: NWU y positive
    assert main(["replay", src, "--out", str(tmp_path / "x.csv"), "--with", "sails"]) == 2
    assert "--with 'sails': unknown addition" in capsys.readouterr().err
    assert main(["replay", src, "--out", str(tmp_path / "x.csv"), "--with", "wind",
                 "--wind", "fast"]) == 2
    assert "--wind 'fast'" in capsys.readouterr().err


def test_an_unwritable_out_is_one_line_before_the_replay(tmp_path, capsys):
    src = write(tmp_path / "m.csv", "t,w1,w2,w3,w4\n0,1,1,1,1\n")
    (tmp_path / "a-file").write_text("")
    out = tmp_path / "a-file" / "s.csv"
    assert main(["replay", src, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"sitl replay: error: --out: cannot write '{out}': "
                   f"'{out.parent}' is not a folder\n")
    assert not (tmp_path / "s.csv").exists()
    assert main(["replay", src, "--out", str(tmp_path)]) == 2
    assert "it is a folder" in capsys.readouterr().err
