"""The sweep's check (trimopt.study.check): the chunk whose worker runs it, the task's reply, and how the
driver takes a reply from a worker."""

import pickle
import warnings
from pathlib import Path

import pytest

from trimopt.errors import ModelError, TrimoptWarning
from trimopt.study import load_sweep
from trimopt.study.check import CheckReply, SweepCheck, check_chunk, check_sweep, checked_sweep
from trimopt.study.continuation import plan

CASES = Path(__file__).resolve().parents[3] / "models" / "cases"


def _spec(tmp_path, body, case="transport_cruise_6dof.toml"):
    path = tmp_path / "s.toml"
    path.write_text(f'case = "{(CASES / case).as_posix()}"\n' + body)
    return load_sweep(path)


GRID = """
[continuation]
along = "altitude"
[[parameters]]
key = "condition.altitude"
values = [9000.0, 11000.0]
[[parameters]]
key = "condition.mach"
values = {machs}
"""


@pytest.mark.parametrize(("machs", "chunk"), [("[0.6, 0.7, 0.8, 0.85]", 1), ("[0.85, 0.8, 0.7, 0.6]", 0),
                                               ("[0.7, 0.75, 0.6, 0.65]", 0), ("[0.6, 0.65, 0.75, 0.7]", 0)])
def test_the_check_runs_on_the_chunk_that_holds_the_base_mach_number(tmp_path, machs, chunk):
    """The transport's case is at Mach 0.85: the chunk with that Mach line checks (its points move the
    check's case); without it, the chunk of the first Mach value, at which the check loads the case too."""
    spec = _spec(tmp_path, GRID.format(machs=machs))
    points = spec.points()
    chunks = plan(spec, points, 2)
    assert check_chunk(spec, points, chunks) == chunk
    if "0.85" in machs:
        assert any(points[i].values["mach"] == 0.85 for i in chunks[chunk])


def test_without_a_mach_or_structural_key_any_chunk_can_reuse_the_check_so_the_first_does(tmp_path):
    spec = _spec(tmp_path, '[[parameters]]\nkey = "condition.altitude"\nvalues = [8000.0, 9000.0, 10000.0]\n')
    assert check_chunk(spec, spec.points(), plan(spec, spec.points(), 2)) == 0


def test_the_check_loads_a_points_case_only_where_every_swept_key_moves_a_loaded_case(tmp_path):
    """Retargetable keys: the first point at the base Mach number, else the first point; a structural key
    (the model route) or none swept: the base case (None)."""
    from trimopt.study.check import check_point

    for machs, want in (("[0.6, 0.85]", {"mach": 0.85, "altitude": 9000.0}), ("[0.7, 0.6]", {"mach": 0.7,
                                                                                        "altitude": 9000.0})):
        spec = _spec(tmp_path, GRID.format(machs=machs))
        i = check_point(spec, spec.points())
        assert spec.points()[i].values == want
    structural = _spec(tmp_path, '[[parameters]]\nkey = "model.route"\nvalues = ["vlm", "linear"]\n')
    assert check_point(structural, structural.points()) is None
    label = _spec(tmp_path, '[[parameters]]\nname = "tag"\nvalues = ["a", "b"]\n')
    assert check_point(label, label.points()) is None


def test_a_case_file_that_does_not_read_leaves_the_check_to_the_last_chunk(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[condition\n")
    spec = _spec(tmp_path, GRID.format(machs="[0.6, 0.85]"))
    spec = type(spec)(**{**spec.__dict__, "case": bad})
    assert check_chunk(spec, spec.points(), [[0, 1], [2, 3]]) == 1


def test_a_sweep_check_task_returns_what_the_driver_needs_its_warnings_and_its_errors(tmp_path):
    """The task's reply equals the driver's own check (columns, solver, trim inputs, input files), carries
    the warnings of the loads once each, and an error as a picklable exception naming file and key."""
    spec = _spec(tmp_path, '[[parameters]]\nkey = "trim.targets.CL"\nvalues = [0.4, 0.5]\n', case="linear_cruise.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrimoptWarning)
        here = checked_sweep(spec, check_sweep(spec), spec.points())
    reply = SweepCheck(spec, tuple(spec.points()), 0).run()
    assert reply.error is None and reply.checked == here
    assert any(c is TrimoptWarning and "over-determined" in m for c, m in reply.warnings)
    assert len(set(reply.warnings)) == len(reply.warnings)
    bad = _spec(tmp_path, '[[parameters]]\nkey = "condition.mach"\nvalues = ["fast"]\n', case="linear_cruise.toml")
    reply = pickle.loads(pickle.dumps(SweepCheck(bad, tuple(bad.points()), 0).run()))
    assert reply.checked is None and isinstance(reply.error, ModelError)
    assert reply.error.key == "parameters[0].key" and reply.error.file == str(bad.path)


class _Pool:
    """An executor that ran the check on a worker (the reply given)."""

    runs_checks = True
    name = "local"

    def __init__(self, reply):
        self.reply = reply

    def check_result(self):
        return self.reply


def test_the_driver_shows_the_workers_check_warnings_and_raises_its_error(tmp_path):
    from trimopt.study.runner import _checked

    spec = _spec(tmp_path, '[[parameters]]\nkey = "condition.mach"\nvalues = [0.5, 0.6]\n', case="linear_cruise.toml")
    checked = SweepCheck(spec, tuple(spec.points()), 0).run().checked
    with pytest.warns(TrimoptWarning, match="from the worker"):
        assert _checked(_Pool(CheckReply(checked, None, [(TrimoptWarning, "from the worker")])), spec, spec.points(), True) is checked
    with pytest.raises(ModelError, match="bad value"):
        _checked(_Pool(CheckReply(None, ModelError("bad value", spec.path, "parameters[0].key"))), spec,
                 spec.points(), True)
