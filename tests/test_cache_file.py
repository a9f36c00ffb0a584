"""Keeping a file for a later process (cosim.cache_file.keep_file): whole or not at all, and
never an error."""
import os

from cosim.cache_file import keep_file


def test_kept_bytes_and_text_read_back_whole(tmp_path):
    assert keep_file(tmp_path / "a" / "b.bin", b"\x00\x01digest") is True
    assert (tmp_path / "a" / "b.bin").read_bytes() == b"\x00\x01digest"
    assert keep_file(tmp_path / "c.json", '{"hurwitz": true}') is True
    assert (tmp_path / "c.json").read_text() == '{"hurwitz": true}'
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["a", "b.bin", "c.json"]


def test_a_new_folder_gets_the_mode_asked_for(tmp_path):
    keep_file(tmp_path / "private" / "x", b"1", folder_mode=0o700)
    assert (tmp_path / "private").stat().st_mode & 0o777 == 0o700


def test_a_file_that_cannot_be_kept_is_false_and_leaves_nothing(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    assert keep_file(blocker / "x", b"1") is False          # its folder cannot be made

    def full_disk(src, dst):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(os, "replace", full_disk)
    assert keep_file(tmp_path / "y", b"2") is False          # failed at the rename
    assert sorted(p.name for p in tmp_path.iterdir()) == ["not-a-folder"]


def test_an_existing_file_is_replaced_whole(tmp_path):
    target = tmp_path / "kept"
    target.write_bytes(b"old and longer")
    keep_file(target, b"new")
    assert target.read_bytes() == b"new"
