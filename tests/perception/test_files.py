"""write_text_atomic: several processes writing one cache file at once (two demos building one template)."""

from concurrent.futures import ProcessPoolExecutor

from perception.files import write_text_atomic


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
