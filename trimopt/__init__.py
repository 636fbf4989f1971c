"""trimopt: trimmed flight states of rigid and elastic aircraft.

The public API is re-exported here; see ``docs/architecture.md`` for the package map.
"""

from trimopt.errors import CouplingError, ModelError, TrimError, TrimoptError

__version__ = "0.1.0"

__all__ = ["CouplingError", "ModelError", "TrimError", "TrimoptError", "__version__"]
