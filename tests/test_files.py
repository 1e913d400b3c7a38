"""Output files are written atomically (``manyquad.files``): a write that fails half way leaves the old file."""

from __future__ import annotations

import pytest

from manyquad.files import write_text
from manyquad.plotting import pyplot, save_figure


def test_write_text_makes_the_folder_and_replaces_the_file(tmp_path):
    path = write_text(tmp_path / "a" / "b.json", "{}\n")
    assert path.read_text() == "{}\n" and [p.name for p in path.parent.iterdir()] == ["b.json"]


def test_a_figure_that_fails_to_save_leaves_the_old_file(tmp_path):
    plt = pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    path = save_figure(fig, tmp_path / "f.svg", dpi=50)
    assert path.read_text().lstrip().startswith("<?xml")
    old = path.read_bytes()
    with pytest.raises(ValueError):
        save_figure(fig, path.with_suffix(".nope"), dpi=50)
    (tmp_path / "f.nope").write_bytes(b"keep")
    with pytest.raises(ValueError):
        save_figure(fig, tmp_path / "f.nope", dpi=50)
    plt.close(fig)
    assert path.read_bytes() == old and (tmp_path / "f.nope").read_bytes() == b"keep"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.nope", "f.svg"]  # no temporary file left


def test_atomic_output_moves_the_written_file_into_place_and_drops_a_failed_one(tmp_path):
    from manyquad.files import atomic_output

    path = tmp_path / "video.mp4"
    path.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_output(path) as tmp:
        assert tmp.name == path.name and tmp.parent != path.parent and not tmp.exists()
        tmp.write_bytes(b"half")
        raise RuntimeError("the writer died")
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["video.mp4"]
    with atomic_output(path) as tmp:
        tmp.write_bytes(b"new")
        assert path.read_bytes() == b"old"  # not replaced before the writer is done
    assert path.read_bytes() == b"new" and [p.name for p in tmp_path.iterdir()] == ["video.mp4"]
