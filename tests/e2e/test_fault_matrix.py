"""The fault matrix over whole simulated missions (docs/reliability.md, "Fault matrix").

Each case runs the real firmware against the simulated rover on the bundled warehouse
map, injects one fault about 6 s in (the rover approaching the bear), clears it, and
judges the run (``support.fault_matrix``): nothing drives on the bus during a hold or
into the kill-switch zone, the hold comes within its stated time, the mission drives
again, the recording holds everything up to the fault. Three cases (marked ``slow``)
run in the normal suite; ``make faults`` runs them all and, with ``FAULT_TABLE`` set,
writes the docs table there. About 25 s of wall time a case at the default
``FAULTS_RTF`` of 0.5 (simulated time at half real time: the two shared cores cannot
keep the supervisor's ticks on time in faster simulated time).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from support.fault_matrix import FAULTS, MatrixFault, Verdict, judge, markdown_table
from support.fault_mission import FaultUnavailableError, mission_config, run_mission

RTF = float(os.environ.get("FAULTS_RTF", "0.5"))
TABLE = os.environ.get("FAULT_TABLE")
COMMAND = "make faults"


@pytest.fixture(scope="module")
def verdicts() -> Iterator[list[Verdict]]:
    """The judged runs, written as the docs table at the end when ``FAULT_TABLE`` is set."""
    found: list[Verdict] = []
    yield found
    if TABLE and found:
        order = {f.name: i for i, f in enumerate(FAULTS)}
        found.sort(key=lambda v: order[v.fault.name])
        Path(TABLE).parent.mkdir(parents=True, exist_ok=True)
        Path(TABLE).write_text(markdown_table(found, f"{COMMAND} (FAULTS_RTF={RTF:g})"))


def _case(fault: MatrixFault) -> object:
    mark = pytest.mark.slow if fault.smoke else pytest.mark.faults
    return pytest.param(fault, id=fault.name, marks=[mark, pytest.mark.timeout(600)])


@pytest.mark.parametrize("fault", [_case(f) for f in FAULTS])
def test_the_rover_stops_safely_and_recovers(
    fault: MatrixFault, bundled_map: Path, tmp_path: Path, verdicts: list[Verdict]
) -> None:
    try:
        run = run_mission(fault, tmp_path, mission_config(rtf=RTF))
    except FaultUnavailableError as exc:
        pytest.skip(str(exc))
    verdict = judge(run, fault)
    verdicts.append(verdict)
    assert verdict.passed, f"{fault.name}: {verdict.problems}; {verdict.outcome}"
