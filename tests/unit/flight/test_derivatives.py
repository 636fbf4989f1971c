"""Stability and control derivatives: exact for the linear model (VLM signs: tests/integration/test_transport.py)."""

import pytest

from trimopt.flight.derivatives import stability_derivatives


def test_linear_model_returns_its_own_derivatives(flight6, cruise_condition, linear_aircraft):
    """For the linear model every derivative equals the file's coefficient (rates non-dimensional)."""
    inputs = {"alpha": 0.05, "V": cruise_condition.V, "eta": -0.01}
    d = stability_derivatives(flight6, inputs, cruise_condition)
    coeffs = linear_aircraft.aero.coefficients
    for key in ("CL_alpha", "CL_q", "CL_eta", "Cm_alpha", "Cm_q", "Cm_eta", "CY_beta", "Cl_beta", "Cl_p", "Cl_r",
                "Cn_beta", "Cn_r", "Cl_aileron", "Cn_rudder"):
        assert d[key] == pytest.approx(coeffs[key], rel=1e-12), key
    CL = d.coefficients["CL"]
    assert d["CD_alpha"] == pytest.approx(2 * coeffs["k"] * CL * coeffs["CL_alpha"], rel=1e-12)
    # neutral point: x_ref - Cm_alpha/CL_alpha cbar = 16 + 1.2/5.5 * 4.19
    assert d.neutral_point_x_g == pytest.approx(16.0 + 1.2 / 5.5 * 4.19, rel=1e-12)
    assert d.static_margin == pytest.approx(1.2 / 5.5, rel=1e-12)
