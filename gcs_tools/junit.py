"""JUnit XML of `gcs fly` results: one <testsuite> per scenario, one <testcase> per check.

A check (an ``expect`` step) that failed is a <failure> whose message carries the measured
value; a step that could not be done (a refused command, a timeout) is an extra <testcase>
with an <error>; checks not reached after it are <skipped>. ``time`` attributes are simulated
seconds, so the file is as reproducible as the flight (the wall time of the whole run is on
the <testsuite> as the property ``wall_s``). Readers: Jenkins, GitLab, GitHub test reporters.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from gcs_tools.runner import ERROR, FAIL, SKIPPED, FlightResult


def _suite(flight: FlightResult) -> ET.Element:
    name = flight.scenario.name
    cases = []
    counts = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0}
    for result in flight.results:
        if not result.is_check and result.outcome not in (ERROR,):
            continue
        case = ET.Element("testcase", {
            "classname": f"gcs_fly.{name}", "name": f"step {result.step.index}: "
            f"{result.step.label}", "time": f"{result.end_s - result.start_s:.3f}"})
        counts["tests"] += 1
        if result.outcome == FAIL:
            counts["failures"] += 1
            ET.SubElement(case, "failure", {"message": result.message, "type": "check"}).text = (
                f"t = {result.start_s:.3f} .. {result.end_s:.3f} s: {result.message}")
        elif result.outcome == ERROR:
            counts["errors"] += 1
            ET.SubElement(case, "error", {"message": result.message, "type": "step"}).text = (
                f"t = {result.start_s:.3f} .. {result.end_s:.3f} s: {result.message}")
        elif result.outcome == SKIPPED:
            counts["skipped"] += 1
            ET.SubElement(case, "skipped", {"message": result.message})
        else:
            ET.SubElement(case, "system-out").text = result.message
        cases.append(case)
    suite = ET.Element("testsuite", {"name": name, **{k: str(v) for k, v in counts.items()},
                                     "time": f"{flight.sim_s:.3f}"})
    properties = ET.SubElement(suite, "properties")
    ET.SubElement(properties, "property", {"name": "wall_s", "value": f"{flight.wall_s:.3f}"})
    if flight.scenario.path is not None:
        ET.SubElement(properties, "property", {"name": "scenario",
                                               "value": str(flight.scenario.path)})
    suite.extend(cases)
    return suite


def junit_xml(flights: Sequence[FlightResult]) -> str:
    """The JUnit XML text of one or more flights (a <testsuites> root)."""
    root = ET.Element("testsuites", {"name": "gcs fly"})
    for flight in flights:
        root.append(_suite(flight))
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, "unicode") + "\n"


def write_junit(path: str | Path, flights: Sequence[FlightResult]) -> None:
    """Write ``junit_xml(flights)`` to ``path`` (its folder is created if needed)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(junit_xml(flights), encoding="utf-8")
