"""Coupling-loop updates (trimopt.fsi.coupling): IQN-ILS reaches the Aitken loop's equilibrium."""

import numpy as np
import pytest
from helpers import MODELS

from trimopt.case import load_case
from trimopt.errors import ModelError
from trimopt.fsi.coupling import CouplingOptions


@pytest.mark.slow
def test_iqn_ils_reaches_the_same_elastic_trim_in_fewer_iterations():
    """Reference: the Aitken loop's elastic trim of the transport. IQN-ILS (secant pairs kept over 4
    solves) gives the same α and η to 1e-9 rad (the loop's tolerance) with fewer coupling iterations."""
    path = MODELS / "cases" / "transport_cruise_elastic.toml"
    aitken = load_case(path, overrides={"coupling.acceleration": "aitken"}).run()
    iqn = load_case(path, overrides={"coupling.acceleration": "iqn-ils"}).run()
    assert aitken.success and iqn.success
    for name in ("alpha", "eta"):
        assert iqn.inputs[name] == pytest.approx(aitken.inputs[name], abs=1e-9)
    assert iqn.extra["coupling"]["coupling_iterations"] < aitken.extra["coupling"]["coupling_iterations"]


def test_acceleration_option_is_validated():
    """Bad values of coupling.acceleration / coupling.reuse are ModelErrors naming the key."""
    with pytest.raises(ModelError, match="coupling.acceleration"):
        CouplingOptions(acceleration="broyden")
    with pytest.raises(ModelError, match="coupling.reuse"):
        CouplingOptions(reuse=-1)
    assert CouplingOptions().method == "aitken" and CouplingOptions(aitken=False).method == "none"
    assert np.isfinite(CouplingOptions(acceleration="iqn-ils").reuse)
