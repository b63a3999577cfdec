"""``TRAFFICSMOOTH_REQUIRE_ALL=1`` (set by ``.ci/run``): a test skipped because a part of the install is missing
(numba, SUMO, Ray, the committed models, the I-24 data, ...) fails instead, naming what is missing, so that a
broken install step cannot turn into a green CI. Without it (``make test`` for a user who installed less) skips
stay skips, and the last lines say how many there were and why (pytest's ``-ra`` summary lists each).

Hooks, imported by ``tests/conftest.py``; ``tests/test_require_all.py`` runs them on a test file of its own.
"""

from __future__ import annotations

import os

import pytest

REQUIRE_ALL_VAR = "TRAFFICSMOOTH_REQUIRE_ALL"
NOT_MISSING = ("this process was started portable", "portable mode")
"""Skip reasons that are about the run or the CPU, not a missing part of the install (a portable process, a CPU
that cannot run the portable kernels): skips even under the switch."""


def require_all() -> bool:
    return os.environ.get(REQUIRE_ALL_VAR, "").strip().lower() in ("1", "true", "yes", "on")


def _reason(report) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail") and require_all():
        reason = _reason(report)
        if not reason.startswith(NOT_MISSING):
            report.outcome = "failed"
            report.longrepr = f"{REQUIRE_ALL_VAR}=1: a required part is missing, so this test cannot run: {reason}"


def pytest_terminal_summary(terminalreporter):
    host = {name: value for reports in terminalreporter.stats.values() for r in reports
            for name, value in getattr(r, "user_properties", ()) if name.startswith("host_")}
    if host:  # what the host-dependent tests checked (tests/test_portable.py: an AVX2 or an AVX-512 host)
        terminalreporter.write_line("checked on this host: " + ", ".join(f"{k.removeprefix('host_')}={v}"
                                                                         for k, v in sorted(host.items())))
    skipped = terminalreporter.stats.get("skipped", [])
    if not skipped:
        return
    reasons = sorted({_reason(r) for r in skipped})
    terminalreporter.write_line(f"{len(skipped)} tests skipped, for: {'; '.join(reasons)}")
    if not require_all():
        terminalreporter.write_line(f"(CI sets {REQUIRE_ALL_VAR}=1, under which a skip for a missing part fails)")
