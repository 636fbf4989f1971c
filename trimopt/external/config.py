"""Configuration of external programs: the ``[coupling.external]`` table and the providers it builds.

* :func:`external_table` — validate the table (errors name the file and ``coupling.external.<key>``);
* :func:`external_loads` — a rigid loads provider run by a program;
* :func:`external_partitioned` — the partitioned FSI provider with either side out of process
  (a JSON-protocol program or CalculiX), on the VLM or on the linear aerodynamics;
* :func:`external_rom` — the monolithic reduced-order model on an external structure's flexibility;
* :func:`external_provider` — the one entry of the case assembly: table + route → provider.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from trimopt.aero.body import WithBodyTerms
from trimopt.aero.vlm_model import CallbackVLM
from trimopt.elastic.linear_vlm import LinearStandIn, LinearVLM
from trimopt.elastic.rom import ReducedOrderAeroelastic
from trimopt.errors import ModelError
from trimopt.external.calculix import calculix_structure
from trimopt.external.loads import ExternalLoads
from trimopt.external.runner import BASE_PLACEHOLDERS, command_argv
from trimopt.external.structure import ExternalStructure
from trimopt.fsi.callback import ElasticVLM
from trimopt.fsi.coupling import ElasticCoupling
from trimopt.structure.wing import build_wing_beam

if TYPE_CHECKING:  # types only
    from trimopt.aircraft import Aircraft
    from trimopt.fsi.iteration import CouplingOptions

__all__ = [
    "EXTERNAL_KEYS",
    "EXTERNAL_ROUTES",
    "external_loads",
    "external_partitioned",
    "external_provider",
    "external_rom",
    "external_table",
]

EXTERNAL_KEYS = ("loads", "structure", "timeout", "keep_runs", "env", "points", "calculix")
#: routes an external program can serve (the loads program: rigid and partitioned only)
EXTERNAL_ROUTES = ("rigid", "partitioned", "partitioned_linear", "rom")


def external_table(table: dict, file=None, key: str = "coupling.external", base_dir=None) -> dict:
    """Validate a case-file table of external solvers; returns keyword arguments of :func:`external_partitioned`.

    Layout (every key optional)::

        [coupling.external]
        loads = ["{python}", "-m", "trimopt.external.worker", "vlm", "{model}", "{input}", "{output}"]
        structure = ["my_fe_wrapper", "{input}", "{output}"]   # list of arguments, or one string,
                                                                # or "calculix" (CalculiX in process)
        timeout = 600.0                                         # s per run
        keep_runs = "runs"                                      # keep run directories here
        env = { OMP_NUM_THREADS = "1" }
        points = "wing_points.txt"                              # structural points of the FE model

        [coupling.external.calculix]                            # with structure = "calculix"
        deck = "wing.inp"                                       # the user's deck (no *STEP) ...
        nset = "LOADS"                                          # ... and its load/displacement nodes
        # or, without deck, the generated wing box: n_chord, n_depth, n_bay, element, depth_tc,
        # front_spar_xc, rear_spar_xc, E, nu, rib_thickness (trimopt.external.wingbox.WingBoxDesign)
        command = ["ccx", "-i", "{job}"]                        # default
        cache_dir = "calculix-cache"                            # generated decks, flexibility matrices

    Relative ``keep_runs``, ``points``, ``deck`` and ``cache_dir`` paths, and a relative program path
    with a ``/`` (``"./wrap.sh"``), are taken relative to ``base_dir`` (default: the directory of
    ``file``); other arguments are passed as written (the program runs in its per-call directory, so
    use absolute paths or placeholders). Errors are :class:`ModelError` naming ``file`` and
    ``key.<name>``.
    """
    if not isinstance(table, dict):
        raise ModelError("expected a table", file, key)
    unknown = sorted(set(table) - set(EXTERNAL_KEYS))
    if unknown:
        raise ModelError(f"unknown key; expected one of {list(EXTERNAL_KEYS)}", file, f"{key}.{unknown[0]}")
    out: dict[str, Any] = {}
    base = Path(base_dir) if base_dir is not None else (Path(file).parent if file else Path.cwd())
    for name, arg in (("loads", "loads_command"), ("structure", "structure_command")):
        if name not in table:
            continue
        if name == "structure" and table[name] == "calculix":
            out["structure_command"] = "calculix"
            continue
        ph = BASE_PLACEHOLDERS + ("model",)
        try:
            argv = list(command_argv(table[name], f"{key}.{name}", ph))
        except ModelError as err:
            raise ModelError(err.detail, file, f"{key}.{name}") from err
        if "/" in argv[0] and not argv[0].startswith("{") and not Path(argv[0]).is_absolute():
            argv[0] = str((base / argv[0]).resolve())  # a relative program path: from the case file
        out[arg] = argv
    if "timeout" in table:
        t = table["timeout"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not t > 0 or not np.isfinite(t):
            raise ModelError(f"expected a positive number of seconds, got {t!r}", file, f"{key}.timeout")
        out["timeout"] = float(t)
    for name, arg in (("keep_runs", "keep_runs"), ("points", "structure_points")):
        if name in table:
            v = table[name]
            if name == "keep_runs" and isinstance(v, bool):
                out[arg] = v or None
                continue
            if not isinstance(v, str) or not v:
                raise ModelError(f"expected a path, got {v!r}", file, f"{key}.{name}")
            out[arg] = base / v
    if "env" in table:
        env = table["env"]
        if not isinstance(env, dict) or not all(isinstance(v, (str, int, float)) and not isinstance(v, bool)
                                                for v in env.values()):
            raise ModelError("expected a table of strings", file, f"{key}.env")
        out["env"] = {k: str(v) for k, v in env.items()}
    if "calculix" in table:
        if out.get("structure_command") != "calculix":
            raise ModelError('a [calculix] table needs structure = "calculix"', file, f"{key}.calculix")
        if not isinstance(table["calculix"], dict):
            raise ModelError("expected a table", file, f"{key}.calculix")
    if out.get("structure_command") == "calculix":
        out["calculix"] = {"options": dict(table.get("calculix", {})), "file": file, "base_dir": base,
                           "key": f"{key}.calculix"}
        if "structure_points" in out:
            raise ModelError("a CalculiX structure takes its points from the deck (nset)", file, f"{key}.points")
    if "structure_points" in out and "structure_command" not in out:
        raise ModelError("points needs a structure command", file, f"{key}.points")
    return out


def _model_placeholders(aircraft: Aircraft, *commands) -> dict:
    """``{"model": aircraft file}``; a command using ``{model}`` needs an aircraft read from a file."""
    if aircraft.source:  # absolute: the program runs in its own working directory
        return {"model": str(Path(aircraft.source).resolve())}
    for c in commands:
        if c is not None and "{model}" in (c if isinstance(c, str) else " ".join(map(str, c))):
            raise ModelError("the command uses {model} but the aircraft was not read from a file", key="command")
    return {}


def _vlm_data(aircraft: Aircraft, what: str):
    if aircraft.aero_model != "vlm":
        raise ModelError(f"{what} needs a vortex-lattice aircraft (its lattice is the exchanged surface mesh)",
                         aircraft.source, "aero.model")
    return aircraft.aero


def external_loads(aircraft: Aircraft, rho: float = 1.225, command=None, timeout: float | None = 3600.0,
                   keep_runs=None, env=None, rotate_geometry: bool | None = None, name: str = "aero_external"):
    """A rigid loads provider for ``aircraft`` run by ``command`` on its vortex lattice.

    The unmodelled-body terms of ``[aero.vlm]`` (CD0, Cm0_body, Cm_alpha_body) are added as for the
    in-process VLM (:class:`~trimopt.aero.body.WithBodyTerms`). ``{model}`` is the aircraft file.
    """
    if command is None:
        raise ModelError("no loads command given", aircraft.source, "coupling.external.loads")
    data = _vlm_data(aircraft, "an external loads program")
    model = ExternalLoads(command, data.lattice, aircraft.reference, control_names=data.control_names, rho=rho,
                          timeout=timeout, keep_runs=keep_runs, env=env,
                          placeholders=_model_placeholders(aircraft, command),
                          rotate_geometry=data.rotate_geometry if rotate_geometry is None else rotate_geometry,
                          name=name)
    if data.has_body_terms:
        return WithBodyTerms(model, data.CD0, data.Cm0_body, data.Cm_alpha_body)
    return model


def _structure_side(aircraft: Aircraft, spec, data, structure_command, structure_points, calculix, timeout,
                    kept, env, ph):
    """The structure of the loop: the wing beam, a JSON-protocol program or CalculiX."""
    surface = next(s for s in data.surfaces if s.name == spec.surface)
    if structure_command is None:
        if structure_points is not None:
            raise ModelError("structure_points needs an external structure command", aircraft.source,
                             "coupling.external.points")
        return build_wing_beam(spec, surface)
    if spec.inertial_relief:
        raise ModelError("inertial relief needs trimopt's beam (an external structure gives no masses)",
                         aircraft.source, "structure.inertial_relief")
    if structure_command == "calculix":
        c = calculix or {}
        return calculix_structure(aircraft, c.get("options"), c.get("file"), c.get("key", "coupling.external.calculix"),
                                  timeout=timeout, keep_runs=kept("structure"), env=env, base_dir=c.get("base_dir"))
    if structure_points is None:
        return ExternalStructure(structure_command, spec=build_wing_beam(spec, surface).spec, timeout=timeout,
                                 keep_runs=kept("structure"), env=env, placeholders=ph, name="structure_external")
    return ExternalStructure(structure_command, points_file=structure_points, timeout=timeout,
                             keep_runs=kept("structure"), env=env, placeholders=ph, name="structure_external")


def _runs(keep_runs):
    runs = None if keep_runs in (None, False) else (
        Path(tempfile.mkdtemp(prefix="trimopt-runs-")) if keep_runs is True else Path(keep_runs))
    return lambda sub: None if runs is None else runs / sub


def external_partitioned(aircraft: Aircraft, mach: float = 0.0, rho: float = 1.225, loads_command=None,
                         structure_command=None, coupling: CouplingOptions | None = None,
                         timeout: float | None = 3600.0, keep_runs=None, env=None, structure_points=None,
                         calculix=None, linear: bool = False):
    """The partitioned FSI provider (:class:`~trimopt.fsi.callback.ElasticVLM`) with external solvers.

    As :func:`trimopt.case.make_aero_model` with ``route="partitioned"`` (or
    ``"partitioned_linear"`` with ``linear=True``), but the loads (``loads_command``) and/or the
    structure (``structure_command``) come from external programs; a side whose command is None stays
    in-process (the callback VLM / the wing beam of ``[structure]``).

    Parameters
    ----------
    aircraft : Aircraft
        A vortex-lattice aircraft with a ``[structure]`` table (elastic surface; the structural points
        default to those of its beam).
    mach : float
        Mach number of the linear aerodynamics (``linear=True``); the VLM takes it per evaluation.
    rho : float
        Density [kg/m^3] of the dimensional loads.
    loads_command, structure_command : list of str or str, optional
        Commands with placeholders ``{input} {output} {workdir} {python} {model}``;
        ``structure_command="calculix"``: :class:`~trimopt.external.calculix.CalculixStructure`.
    coupling : CouplingOptions, optional
    timeout : float or None
        Seconds per external run.
    keep_runs : path-like or True, optional
        Keep run directories (``<keep_runs>/loads`` and ``<keep_runs>/structure``).
    env : dict, optional
        Extra environment variables of the programs.
    structure_points : path-like, optional
        Points file of the external structure (:func:`~trimopt.external.structure.read_points_file`)
        instead of the beam's points.
    calculix : dict, optional
        ``{"options": [coupling.external.calculix] table, "file": …, "base_dir": …}`` (from
        :func:`external_table`).
    linear : bool
        The linear elastic aerodynamics (:class:`~trimopt.elastic.linear_vlm.LinearVLM`) instead of the
        VLM on the deformed lattice (needs an in-process loads side).
    """
    spec = aircraft.extra.get("structure")
    data = _vlm_data(aircraft, "the partitioned route")
    if spec is None:
        raise ModelError("the partitioned route needs a [structure] table", aircraft.source, "structure")
    ph = _model_placeholders(aircraft, loads_command,
                             None if structure_command == "calculix" else structure_command)
    kept = _runs(keep_runs)
    vlm: LinearVLM | CallbackVLM | ExternalLoads
    if loads_command is None:
        vlm = (LinearVLM(data.lattice, aircraft.reference, mach, data.control_names, rho) if linear else
               CallbackVLM(data.lattice, aircraft.reference, control_names=data.control_names,
                           rotate_geometry=True, rho=rho, name="aero_vlm_elastic"))
    elif linear:
        raise ModelError("the partitioned_linear route uses trimopt's linear aerodynamics, not a loads program",
                         aircraft.source, "coupling.external.loads")
    else:
        vlm = ExternalLoads(loads_command, data.lattice, aircraft.reference, control_names=data.control_names,
                            rho=rho, timeout=timeout, keep_runs=kept("loads"), env=env, placeholders=ph,
                            rotate_geometry=True, name="loads_external")
    beam = _structure_side(aircraft, spec, data, structure_command, structure_points, calculix, timeout, kept,
                           env, ph)
    link = ElasticCoupling(vlm, beam, spec.surface)
    # a linear predictor for the simultaneous trim where its iterations are cheap: the beam in process
    stand_in = None if linear or structure_command is not None else \
        LinearStandIn(link, aircraft.reference, tuple(data.control_names), rho)
    return ElasticVLM(vlm, link, coupling, body_terms=(data.CD0, data.Cm0_body, data.Cm_alpha_body),
                      linear_stand_in=stand_in)


def external_rom(aircraft: Aircraft, mach: float = 0.0, rho: float = 1.225, structure_command=None,
                 n_modes: int | None = None, timeout: float | None = 3600.0, keep_runs=None, env=None,
                 structure_points=None, calculix=None) -> ReducedOrderAeroelastic:
    """The reduced-order model (:class:`~trimopt.elastic.rom.ReducedOrderAeroelastic`) on an external structure.

    The structure must give its point flexibility (``flexibility_matrix_points()``, as
    :class:`~trimopt.external.calculix.CalculixStructure`: one multi-step ccx run of unit loads).
    """
    spec = aircraft.extra.get("structure")
    data = _vlm_data(aircraft, "the rom route")
    if spec is None:
        raise ModelError("the rom route needs a [structure] table", aircraft.source, "structure")
    structure = _structure_side(aircraft, spec, data, structure_command, structure_points, calculix, timeout,
                                _runs(keep_runs), env, _model_placeholders(aircraft))
    if not hasattr(structure, "flexibility_matrix_points"):
        raise ModelError('the rom route needs a structure that gives its flexibility (structure = "calculix")',
                         aircraft.source, "coupling.external.structure")
    linear = LinearVLM(data.lattice, aircraft.reference, mach, data.control_names, rho)
    link = ElasticCoupling(linear, structure, spec.surface)
    return ReducedOrderAeroelastic(linear, link, n_modes=n_modes, body_terms=(data.CD0, data.Cm0_body,
                                                                                data.Cm_alpha_body),
                                   aircraft_mass=aircraft.mass.mass, inertial_relief=False)


def external_provider(table: dict, path, aircraft: Aircraft, condition, route: str,
                      coupling: CouplingOptions | None = None, n_modes: int | None = None):
    """The loads provider of a case with a ``[coupling.external]`` table on ``route``.

    Parameters
    ----------
    table : dict
        ``[coupling.external]`` (:func:`external_table`).
    path : path-like
        The case file (messages, relative paths).
    aircraft : Aircraft
    condition : FlightCondition
        Its ``mach`` and ``rho`` [kg/m^3].
    route : {"rigid", "partitioned", "partitioned_linear", "rom"}
    coupling : CouplingOptions, optional
    n_modes : int, optional
        Flexibility modes per side of the ``rom`` route (default all).

    Raises
    ------
    ModelError
        A bad table, or a combination the route cannot take (a loads program on the linear routes,
        a structure on the rigid one), naming ``path`` and the key.
    """
    kw = external_table(table, path)
    mach, rho = condition.mach, condition.rho
    if route == "rigid":
        if "loads_command" not in kw or kw.get("structure_command") or kw.get("structure_points") is not None:
            raise ModelError("the rigid route takes only an external 'loads' command", path, "coupling.external")
        return external_loads(aircraft, rho, kw["loads_command"], timeout=kw.get("timeout", 3600.0),
                              keep_runs=kw.get("keep_runs"), env=kw.get("env"))
    if route in ("partitioned", "partitioned_linear"):
        return external_partitioned(aircraft, mach, rho, coupling=coupling, linear=route == "partitioned_linear",
                                    **kw)
    if route == "rom":
        if "loads_command" in kw:
            raise ModelError("the rom route uses trimopt's linear aerodynamics, not a loads program", path,
                             "coupling.external.loads")
        return external_rom(aircraft, mach, rho, n_modes=n_modes, **kw)
    raise ModelError(f"external solvers are available on the routes {EXTERNAL_ROUTES}, not {route!r}", path,
                     "model.route")
