"""The termination table is complete and Ipopt statuses map onto it."""

from trimopt.trim.status import IPOPT_STATUS, TERMINATION_TABLE, TrimStatus, ipopt_status


def test_every_status_in_table():
    assert set(TERMINATION_TABLE) == set(TrimStatus)
    assert {s for s in TrimStatus if s.success} == {
        TrimStatus.QUALITY_TOLERANCE, TrimStatus.STEP_TOLERANCE, TrimStatus.OPTIMAL}


def test_paper_criteria_are_distinct_statuses():
    """The paper's five criteria (1)-(5) are five distinct statuses."""
    marks = {desc[:3] for ok, desc in TERMINATION_TABLE.values() if desc.startswith("(")}
    assert marks == {"(1)", "(2)", "(3)", "(4)", "(5)"}


def test_ipopt_mapping():
    assert ipopt_status("Solve_Succeeded") is TrimStatus.OPTIMAL
    assert ipopt_status("Infeasible_Problem_Detected") is TrimStatus.INFEASIBLE
    assert ipopt_status("Maximum_Iterations_Exceeded") is TrimStatus.MAX_ITERATIONS
    assert ipopt_status("something new") is TrimStatus.SOLVER_ERROR
    assert all(isinstance(v, TrimStatus) for v in IPOPT_STATUS.values())
