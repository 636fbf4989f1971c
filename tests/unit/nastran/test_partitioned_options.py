"""The SOL 144 loop's options (trimopt.nastran.partitioned.PartitionedOptions): checked, naming their own keys."""

import pytest

from trimopt.errors import ModelError
from trimopt.nastran.partitioned import PartitionedOptions


def test_options_map_to_the_loop_and_name_their_keys():
    """Defaults: IQN-ILS, the loop's criterion B at 1e-14; bad values are ModelErrors naming partitioned.<field>
    (not the aircraft loop's coupling.<field>); the old positional order (tol, max_iterations, relaxation,
    fd_step) still holds."""
    opts = PartitionedOptions()
    loop = opts.coupling()
    assert loop.method == "iqn-ils" and loop.tol_coefficients == 1e-14 and loop.max_iterations == 200
    assert PartitionedOptions(1e-10, 50, 0.5, 1e-7).coupling().relaxation == 0.5
    with pytest.raises(ModelError, match="partitioned.relaxation"):
        PartitionedOptions(relaxation=2.0).coupling()
    with pytest.raises(ModelError, match="partitioned.acceleration"):
        PartitionedOptions(acceleration="broyden").coupling()
    with pytest.raises(ModelError, match="partitioned.tol"):
        PartitionedOptions(tol=0.0).coupling()
