"""Issue 13 item 2: a failing loads provider ends the trim as loads_failed *without* CasADi printing
the Python traceback and a dump of the Function inputs (twice) on stderr/stdout."""

import json

import numpy as np
import pytest
from calculix_check import require_module
from helpers import MODELS, make_problem

from trimopt.aero.base import AeroCallback, AeroModelBase
from trimopt.cli import main
from trimopt.errors import CouplingError
from trimopt.flight.eom import FlightModel
from trimopt.trim.newton import NewtonOptions
from trimopt.trim.solve import solve
from trimopt.trim.status import TrimStatus


class FailingAero(AeroModelBase):
    """The linear model's coefficients through a Callback that fails above alpha_fail."""

    expensive = True

    def __init__(self, inner, alpha_fail):
        self.inner, self.alpha_fail = inner, alpha_fail
        self.control_names = inner.control_names
        self._cb = None

    def evaluate(self, state, controls, V, mach):
        if state[0] > self.alpha_fail:
            self.last_error = CouplingError(f"FSI loop diverged at alpha = {state[0]:.4f} rad")
            raise self.last_error
        return np.asarray(self.inner.function()(state, controls, V, mach)).ravel()

    def function(self):
        if self._cb is None:
            self._cb = AeroCallback("aero_failing", len(self.control_names), self.evaluate,
                                    opts={"enable_fd": True})
        return self._cb


@pytest.mark.parametrize("method", ["newton", "ipopt"])
def test_failing_callback_prints_nothing(flight3, cruise_condition, capfd, method):
    aero = FailingAero(flight3.aero, alpha_fail=0.01)
    model = FlightModel(flight3.aircraft, aero, dof=3)
    problem = make_problem(model, cruise_condition)
    options = NewtonOptions(jacobian="fd") if method == "newton" else None
    r = solve(problem, method, options)
    assert r.status is TrimStatus.LOADS_FAILED and not r.success
    assert "FSI loop diverged" in r.message
    captured = capfd.readouterr()
    for text in (captured.out, captured.err):
        assert "Traceback" not in text and "Input 0" not in text and "CouplingError" not in text


def test_external_program_failure_from_cli(tmp_path, capfd):
    """The issue's reproduction: loads = ["/bin/false"] in the external elastic case → exit 1, the
    message in the JSON and on screen, no traceback."""
    src = (MODELS / "cases" / "transport_cruise_elastic_external.toml").read_text()
    lines = [('loads = ["/bin/false"]' if ln.startswith("loads = ") else ln) for ln in src.splitlines()]
    case = tmp_path / "case.toml"
    case.write_text("\n".join(lines).replace('"../transport.toml"', f'"{(MODELS / "transport.toml").as_posix()}"'))
    out = tmp_path / "r.json"
    assert main(["trim", str(case), "-o", str(out)]) == 1
    r = json.loads(out.read_text())
    assert r["status"] == "loads_failed" and "/bin/false" in r["message"]
    captured = capfd.readouterr()
    assert "Traceback" not in captured.err + captured.out and "Input 0" not in captured.err + captured.out
    assert "loads_failed" in captured.out and "/bin/false" in captured.out
    assert main(["trim", str(case), "--verbose"]) == 1  # --verbose adds the provider's own error
    captured = capfd.readouterr()
    assert "provider error (CouplingError)" in captured.out and "Traceback" not in captured.err


def test_direct_calls_still_raise_and_nothing_stays_pending(flight3):
    """Outside call_numeric a failing Callback raises as before (RuntimeError), and a later good
    evaluation is not poisoned by the earlier failure."""
    aero = FailingAero(flight3.aero, alpha_fail=0.01)
    f = aero.function()
    with pytest.raises(RuntimeError):
        f([0.05, 0, 0, 0, 0], [0, 0, 0], 200.0, 0.6)
    good = np.asarray(f([0.0, 0, 0, 0, 0], [0, 0, 0], 200.0, 0.6)).ravel()
    assert np.all(np.isfinite(good))


def test_nastran_coupling_loop_failure_prints_nothing(capfd, monkeypatch):
    """The SOL 144 partitioned loop's Callback (trimopt.nastran.partitioned) follows the same rule."""
    require_module("pyNastran")
    from trimopt.nastran.case import build_case
    from trimopt.nastran.partitioned import CouplingLoop
    from trimopt.nastran.read import read_bdf

    def diverge(self, x, u0=None):
        raise CouplingError("the SOL 144 coupling loop did not converge (test)")

    monkeypatch.setattr(CouplingLoop, "solve", diverge)
    case = build_case(read_bdf(MODELS / "nastran" / "ha144a.bdf"), 1, variant="restrained", route="partitioned")
    r = solve(case.problem, "newton")
    assert r.status is TrimStatus.LOADS_FAILED and "did not converge (test)" in r.message
    captured = capfd.readouterr()
    assert "Traceback" not in captured.out + captured.err and "Input 0" not in captured.out + captured.err
