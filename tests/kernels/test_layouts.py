"""The observation and action layout tables (kernels/observation.py, kernels/action_layout.py)."""

import pytest

from manyquad.kernels import action_layout as al
from manyquad.kernels import observation as ob


def test_the_paper_layouts_are_the_paper_s():
    assert ob.observation_layout() == ob.OBS_LAYOUT and ob.layout_dim(ob.OBS_LAYOUT) == ob.OBS_DIM == 53
    assert al.action_dim(al.PAPER_ACTION_LAYOUT) == 8 and al.rest_action(al.PAPER_ACTION_LAYOUT) == [-1.0] * 8
    offsets = ob.obs_offsets(ob.OBS_LAYOUT)
    assert (offsets.projected_gravity_b, offsets.previous_action, offsets.cpg_omega) == (0, 25, 49)
    assert (offsets.heading, offsets.command, offsets.action_size) == (-1, -1, 8)
    assert (al.AMPLITUDE_OFFSET, al.FREQUENCY_OFFSET) == (0, 4)


def test_optional_blocks_follow_the_paper_s_and_a_wider_action_widens_the_previous_action():
    layout = ob.observation_layout(12, heading=True, command=True)
    assert [name for name, _ in layout][-2:] == ["heading", "command"]
    assert ob.layout_dim(layout) == 53 + 4 + 2 + 3
    offsets = ob.obs_offsets(layout)
    assert offsets.action_size == 12 and offsets.command == ob.layout_dim(layout) - 3
    assert ob.layout_slice(layout, "command") == slice(59, 62) and offsets.heading == 57
    assert offsets.cpg_r == ob.layout_slice(layout, "cpg_r").start == 25 + 12


def test_a_layout_with_an_unknown_or_missing_block_is_refused():
    with pytest.raises(ValueError, match="unknown"):
        ob.obs_offsets((*ob.OBS_LAYOUT, ("terrain_scan", 5)))
    with pytest.raises(ValueError, match="missing"):
        ob.obs_offsets(ob.OBS_LAYOUT[1:])
