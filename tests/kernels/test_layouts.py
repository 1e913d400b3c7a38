"""The observation and action layout tables (kernels/observation.py, kernels/action_layout.py)."""

import pytest

from manyquad.kernels import action_layout as al
from manyquad.kernels import observation as ob


def test_the_paper_layouts_are_the_paper_s():
    assert ob.observation_layout() == ob.OBS_LAYOUT and ob.layout_dim(ob.OBS_LAYOUT) == ob.OBS_DIM == 53
    assert al.action_dim(al.PAPER_ACTION_LAYOUT) == 8 and al.rest_action(al.PAPER_ACTION_LAYOUT) == [-1.0] * 8
    offsets = ob.obs_offsets(ob.OBS_LAYOUT)
    assert (offsets.projected_gravity_b, offsets.previous_action, offsets.cpg_omega) == (0, 25, 49)
    assert (offsets.heading, offsets.action_size) == (-1, 8)
    assert (al.AMPLITUDE_OFFSET, al.FREQUENCY_OFFSET) == (0, 4)


def test_the_heading_block_follows_the_paper_s():
    layout = ob.observation_layout(8, heading=True)
    assert layout[:-1] == ob.OBS_LAYOUT and layout[-1] == ("heading", 2)
    assert ob.obs_offsets(layout).heading == 53 and ob.layout_slice(layout, "heading") == slice(53, 55)


def test_a_layout_with_an_unknown_or_missing_block_is_refused():
    with pytest.raises(ValueError, match="unknown"):
        ob.obs_offsets((*ob.OBS_LAYOUT, ("terrain_scan", 5)))
    with pytest.raises(ValueError, match="missing"):
        ob.obs_offsets(ob.OBS_LAYOUT[1:])
