"""write_text_whole: the file is replaced, never rewritten in place, and a failed write leaves it."""

import pytest

from r2rdreamer.core.files import write_text_whole


def test_a_reader_of_the_old_file_keeps_its_whole_text_and_the_new_one_is_whole(tmp_path):
    path = tmp_path / "policy.yaml"
    path.write_text("batch: 32\n")
    reading = path.open()  # another run, between opening the file and reading it
    assert write_text_whole(path, "batch: 64\n") == path
    assert reading.read() == "batch: 32\n"
    reading.close()
    assert path.read_text() == "batch: 64\n"
    assert [p.name for p in tmp_path.iterdir()] == ["policy.yaml"]  # no temporary left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "cell.json"
    path.write_text("{}\n")
    with pytest.raises(TypeError):
        write_text_whole(path, b"not text")
    assert path.read_text() == "{}\n"
    assert [p.name for p in tmp_path.iterdir()] == ["cell.json"]
