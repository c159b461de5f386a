"""The cache files: several processes writing one at once (two demos building one template), and
the files other code made removed."""

from concurrent.futures import ProcessPoolExecutor

from perception.files import remove_other_versions, write_text_atomic


def _write_many(args) -> None:
    path, k = args
    for i in range(200):
        write_text_atomic(path, f"writer {k} write {i} " + "x" * 4000)


def test_processes_writing_one_file_at_once_leave_one_whole_write_and_no_temporary_file(tmp_path):
    path = tmp_path / "cache" / "tee.json"
    with ProcessPoolExecutor(4) as pool:
        list(pool.map(_write_many, [(path, k) for k in range(4)]))  # a failed rename would raise here
    text = path.read_text()
    assert text.startswith("writer ") and text.endswith("x" * 4000) and len(text.split()) == 5
    assert [p.name for p in path.parent.iterdir()] == ["tee.json"]


def test_a_cache_file_replaces_only_its_own_key_made_by_other_code(tmp_path):
    names = ["tee-k1-aaa.json", "tee-k1-bbb.json", "tee-k2-aaa.json", "tee-small-k1-aaa.json", "tee-k1-x-y.json"]
    for n in names:
        (tmp_path / n).write_text("{}")
    (tmp_path / "tee-k1-ccc.json").write_text("{}")
    removed = remove_other_versions(tmp_path / "tee-k1-ccc.json")
    assert sorted(p.name for p in removed) == ["tee-k1-aaa.json", "tee-k1-bbb.json"]
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == ["tee-k1-ccc.json", "tee-k1-x-y.json", "tee-k2-aaa.json", "tee-small-k1-aaa.json"]
