"""Command-line value types: what they accept and the error text for what they refuse."""

from __future__ import annotations

import argparse

import pytest

from sitl import argtypes


@pytest.mark.parametrize(("fn", "text", "value"), [
    (argtypes.positive_float, "0.5", 0.5), (argtypes.duration, "60", 60.0),
    (argtypes.speedup, "max", None), (argtypes.speedup, "10", 10.0),
    (argtypes.instance, "0", 0), (argtypes.instance, "254", 254), (argtypes.seed, "7", 7),
    (argtypes.address, "127.0.0.1:9002", ("127.0.0.1", 9002)),
    (argtypes.link_timeout, "300", 300.0), (argtypes.link_timeout, "0.5", 0.5),
    (argtypes.link_timeout, "0", None),
])
def test_accepted(fn, text, value):
    assert fn(text) == value


@pytest.mark.parametrize(("fn", "text", "message"), [
    (argtypes.positive_float, "-1", "'-1' must be a positive number"),
    (argtypes.positive_float, "nan", "'nan' must be a positive number"),
    (argtypes.duration, "0", "'0' is not a positive number of seconds"),
    (argtypes.speedup, "fast", "'fast' is not a positive number or 'max'"),
    (argtypes.speedup, "inf", "'inf' is not a positive number or 'max'"),
    (argtypes.instance, "255", "'255' is not an instance number in 0..254"),
    (argtypes.instance, "x", "'x' is not an instance number"),
    (argtypes.seed, "-3", "'-3' is not a seed"),
    (argtypes.address, "localhost", "'localhost' is not HOST:PORT"),
    (argtypes.address, "h:70000", "'h:70000' is not HOST:PORT"),
    (argtypes.link_timeout, "-1", r"'-1' is not a number of seconds >= 0 \(0: wait for ever\)"),
    (argtypes.link_timeout, "inf", "'inf' is not a number of seconds >= 0"),
])
def test_refused_with_the_value_named(fn, text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        fn(text)


def test_output_file_is_checked_without_creating_anything(tmp_path):
    import os

    from sitl.argtypes import output_file

    assert output_file(str(tmp_path / "new" / "deeper" / "out.csv")).endswith("out.csv")
    assert not (tmp_path / "new").exists()
    (tmp_path / "a-file").write_text("")
    for path, problem in [(tmp_path, "it is a folder"),
                          (tmp_path / "a-file" / "x.csv", "is not a folder"),
                          ("", "an output file name is needed")]:
        with pytest.raises(argparse.ArgumentTypeError, match=problem):
            output_file(str(path))
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(argparse.ArgumentTypeError, match="is not writable"):
            output_file(str(locked / "x.csv"))
