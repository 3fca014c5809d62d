"""Content digests: equal content, equal digest; any change, another."""

import hashlib

from replicate.hashing import file_digest, folder_digest, json_key, sources_digest


def test_file_digest_is_the_sha256_of_the_bytes_read_in_blocks(tmp_path):
    data = bytes(range(256)) * 9000                       # over two 1 MiB blocks
    (tmp_path / "f").write_bytes(data)
    assert file_digest(tmp_path / "f") == hashlib.sha256(data).hexdigest()


def test_folder_digest_follows_names_and_contents_and_skips_hidden_files(tmp_path):
    (tmp_path / "a.pts").write_text("1 2")
    (tmp_path / "b.pts").write_text("3 4")
    before = folder_digest(tmp_path)
    (tmp_path / ".marks-key").write_text("anything")
    assert folder_digest(tmp_path) == before
    (tmp_path / "b.pts").write_text("3 5")
    assert folder_digest(tmp_path) != before
    (tmp_path / "b.pts").write_text("3 4")
    (tmp_path / "b.pts").rename(tmp_path / "c.pts")
    assert folder_digest(tmp_path) != before


def test_sources_digest_of_named_modules_and_subpackages(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("x = 1\n")
    (tmp_path / "a.py").write_text("y = 2\n")
    (tmp_path / "b.py").write_text("z = 3\n")
    whole, some = sources_digest(tmp_path), sources_digest(tmp_path, ["pkg", "a.py"])
    (tmp_path / "b.py").write_text("z = 4\n")
    assert sources_digest(tmp_path, ["pkg", "a.py"]) == some and sources_digest(tmp_path) != whole
    (tmp_path / "pkg" / "m.py").write_text("x = 2\n")
    assert sources_digest(tmp_path, ["pkg", "a.py"]) != some


def test_json_key_ignores_the_order_of_parts():
    assert json_key(a=1, b=[2, "x"]) == json_key(b=[2, "x"], a=1) != json_key(a=1, b=[2, "y"])
