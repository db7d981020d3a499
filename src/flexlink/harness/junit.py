"""JUnit XML for CI: one testcase per scenario, FMU and output."""
from __future__ import annotations

from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring


def junit_xml(results) -> bytes:
    suites = Element("testsuites", name="flexlink validation")
    for r in results:
        suite = SubElement(suites, "testsuite", name=r.case.id, time=f"{r.wall_time:.3f}")
        names = list(r.case.scenario.tolerances)
        metrics = {m.name: m for m in r.outputs}
        failures = errors = 0
        for name in names:
            case = SubElement(suite, "testcase", classname=f"{r.case.scenario.name}.{r.case.fmu.label}",
                              name=name, time=f"{r.wall_time / max(1, len(names)):.3f}")
            m = metrics.get(name)
            if m is None:
                errors += 1
                error = SubElement(case, "error", message=r.message or r.status)
                error.text = r.log
            elif not m.passed:
                failures += 1
                SubElement(case, "failure", message="; ".join(m.reasons)).text = _details(m)
            else:
                SubElement(case, "system-out").text = _details(m)
        suite.set("tests", str(len(names)))
        suite.set("failures", str(failures))
        suite.set("errors", str(errors))
    indent(suites)
    return tostring(suites, encoding="utf-8", xml_declaration=True)


def _details(m) -> str:
    return (f"max |error| {m.max_abs:.6g} at t = {m.time_of_max:g} s; max |error| / range "
            f"{m.max_rel_range:.3g}; rms {m.rms:.6g}; L1 {m.l1:.6g}; outside tube {m.tube_fraction:.2%}")


def write_junit(results, path: Path) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_bytes(junit_xml(results))
