"""A contact sheet with fewer spheres than cells shows the environment in its last cells, as
behind every sphere, not black."""

import numpy as np

from pbrtool.jobs.preview import PreviewOptions, preview
from tests.common import MATERIALS


def test_the_empty_cells_of_a_sheet_show_the_view_behind_the_spheres():
    names = ["gold.json", "plastic.json", "copper.json"]  # 3 spheres: a 2 x 2 sheet
    image = preview(PreviewOptions(materials=[MATERIALS / n for n in names], size=16, output=None, env="sky")).image
    assert image.radiance.shape == (32, 32, 3)
    empty = image.radiance[16:, 16:]
    first, covered = image.radiance[:16, :16], image.sphere_mask[:16, :16]
    assert empty.min() > 0 and not image.sphere_mask[16:, 16:].any()
    assert np.array_equal(empty[~covered], first[~covered])  # the same view, where no sphere is
