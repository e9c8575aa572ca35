import numpy as np

from pbrtool.ibl import dfg
from pbrtool.render.model import DfgTable


def test_dfg_rows_on_demand_are_the_tables_rows():
    quality = dfg.DfgQuality("quadrature", 64)
    whole = DfgTable(dfg.bake(16, cloth=True, quality=quality))
    lazy = DfgTable.on_demand(16, cloth=True, quality=quality)
    n_dot_v = np.linspace(0.0, 1.0, 33)
    for roughness in (0.0, 0.3, 1.0):
        assert np.array_equal(lazy.lookup(n_dot_v, roughness), whole.lookup(n_dot_v, roughness))
    assert np.flatnonzero(lazy.baked).tolist() == [0, 1, 4, 5, 14, 15]  # two rows about each roughness
