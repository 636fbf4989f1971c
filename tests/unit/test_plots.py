"""The figure helpers of trimopt/plots.py: what they mark on the loads plots."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from helpers import MODELS  # noqa: E402

from trimopt.case import load_case  # noqa: E402
from trimopt.plots import _planform_breaks, plot_section_loads  # noqa: E402
from trimopt.post.state import trimmed_state  # noqa: E402


@pytest.fixture(scope="module")
def rigid_state():
    case = load_case(MODELS / "cases" / "transport_cruise.toml")
    return trimmed_state(case, case.run())


def test_the_crank_is_marked_on_the_section_loads(rigid_state):
    """The transport wing's one interior section, the Yehudi break at 35 % of the semi-span (docs/references.md,
    the CRM stations), is drawn as a dotted line on every loads plot of the wing and on none of the tail's
    (two sections: no break). Before session 14 nothing marked it, and the torsion step there looked like a
    gradual ramp between two cuts."""
    states = {"rigid": rigid_state}
    assert _planform_breaks(states, "wing", 1) == [pytest.approx(0.35, abs=2e-3)]
    assert _planform_breaks(states, "htail", 1) == []
    fig, axes = plt.subplots(1, 3)
    plot_section_loads(axes, states, surface="wing")
    for ax in axes:
        marks = [ln for ln in ax.lines if ln.get_linestyle() == ":"]
        assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(35.0, abs=0.2)
    plt.close(fig)
