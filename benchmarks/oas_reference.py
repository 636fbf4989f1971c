"""Write OpenAeroStruct's own CRM wing and tube analysis as a reference file for the tests.

One OAS aerostructural analysis (the like-for-like case of ``bench_elastic.py``: ``generate_mesh`` CRM,
60 x 8 panels per side, tube spar at 0.35 c, alpha 5 deg, Mach 0.85 with OAS's compressible VLM, the
transport case's V and density, no weight relief) gives the model's arrays (:class:`oas_crm.OASWing`) and
OAS's answers (lift, tip z displacement, NLBGS iterations). The JSON holds both, with OAS's version, so
``tests/integration/test_oas_reference.py`` can hold trimopt's analysis of the same model against OAS
without OAS installed::

    .venv-bench/bin/python benchmarks/oas_reference.py tests/data/oas/crm_tube_alpha5.json
"""

from __future__ import annotations

import json
import sys
import warnings
from datetime import date
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_elastic import N_CHORD, N_SPAN, OAS_ALPHA_DEG, ROM_CASE, oas_analysis  # noqa: E402

from trimopt.case import load_case  # noqa: E402


def main(argv=None) -> int:
    out = Path((argv or sys.argv[1:])[0])
    import openaerostruct
    import openmdao
    import openmdao.api as om

    cond = load_case(ROM_CASE).condition
    flight = {"V": cond.V, "rho": cond.rho, "a": cond.a, "mach": cond.mach}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, wing = oas_analysis(om, flight, OAS_ALPHA_DEG)
    if wing is None:
        raise SystemExit(f"OAS failed: {res}")
    data = {
        "source": (f"OpenAeroStruct {openaerostruct.__version__} (OpenMDAO {openmdao.__version__}), "
                   f"benchmarks/oas_reference.py, {date.today().isoformat()}: one aerostructural analysis "
                   "(AerostructGeometry + AerostructPoint, NonlinearBlockGS + Aitken), compressible VLM, "
                   "tube spar, no weight relief"),
        "flight": {"alpha_deg": OAS_ALPHA_DEG, **flight},
        "mesh": {"n_span_per_side": N_SPAN, "n_chord": N_CHORD, "generate_mesh": "CRM, cosine spacing"},
        "oas": {"lift_N": res["lift"], "tip_z_m": res["tip"], "iterations": res["iterations"]},
        "wing": {"mesh_g": wing.mesh_g.tolist(), "nodes_g": wing.nodes_g.tolist(), "radius": wing.radius.tolist(),
                 "thickness": wing.thickness.tolist(), "E": wing.E, "G": wing.G},
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"{out}: OAS lift {res['lift']:.6g} N, tip {res['tip']:.6g} m, {res['iterations']} iterations")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
