"""The observation and action layout tables (kernels/observation_layout.py, kernels/action_layout.py)."""

import pytest

from manyquad.kernels import action_layout as al
from manyquad.kernels import observation as ob


def test_the_paper_layouts_are_the_paper_s():
    assert ob.observation_layout() == ob.OBS_LAYOUT and ob.layout_dim(ob.OBS_LAYOUT) == ob.OBS_DIM == 53
    assert al.action_dim(al.action_layout(False)) == 8 and al.rest_action(al.PAPER_ACTION_LAYOUT) == [-1.0] * 8
    offsets = ob.obs_offsets(ob.OBS_LAYOUT)
    assert (offsets.projected_gravity_b, offsets.previous_action, offsets.cpg_omega) == (0, 25, 49)
    assert (offsets.heading, offsets.command, offsets.action_size) == (-1, -1, 8)


def test_optional_blocks_follow_the_paper_s_and_steering_widens_the_previous_action():
    layout = ob.observation_layout(al.action_dim(al.action_layout(True)), heading=True, command=True)
    assert [name for name, _ in layout][-2:] == ["heading", "command"]
    assert ob.layout_dim(layout) == 53 + 8 + 2 + 3
    offsets = ob.obs_offsets(layout)
    assert offsets.action_size == 16 and offsets.command == ob.layout_dim(layout) - 3
    assert ob.layout_slice(layout, "command") == slice(63, 66) and offsets.heading == 61
    assert offsets.cpg_r == ob.layout_slice(layout, "cpg_r").start == 25 + 16


def test_a_layout_with_an_unknown_or_missing_block_is_refused():
    with pytest.raises(ValueError, match="unknown"):
        ob.obs_offsets((*ob.OBS_LAYOUT, ("terrain_scan", 5)))
    with pytest.raises(ValueError, match="missing"):
        ob.obs_offsets(ob.OBS_LAYOUT[1:])


def test_the_steering_action_keeps_the_paper_s_offsets():
    steering = al.action_layout(True)
    assert steering[:2] == al.PAPER_ACTION_LAYOUT and al.action_dim(steering) == 16
    assert [al.block_offset(steering, n) for n in ("amplitude", "frequency", "stride_x", "stride_y")] == [0, 4, 8, 12]
    assert (al.AMPLITUDE_OFFSET, al.FREQUENCY_OFFSET, al.STRIDE_X_OFFSET, al.STRIDE_Y_OFFSET) == (0, 4, 8, 12)
    assert al.rest_action(steering) == [-1.0] * 8 + [0.0] * 8
