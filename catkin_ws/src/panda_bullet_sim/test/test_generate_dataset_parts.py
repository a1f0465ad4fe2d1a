"""generate_dataset --shard I/N and --merge: two parts run side by side and merged make the file
one command makes, item for item; bad parts and a merge with shards missing are refused."""

import subprocess

import h5py
import numpy as np

COMMON = [
    "--kind",
    "dynamics",
    "--count",
    "10",
    "--steps",
    "4",
    "--shard-size",
    "3",
    "--no-images",
    "--seed",
    "5",
]


def generate(*args):
    return ["rosrun", "panda_bullet_sim", "generate_dataset", *COMMON, *map(str, args)]


def test_two_parts_side_by_side_then_merged_equal_one_run(tmp_path):
    one = subprocess.run(generate("--out", tmp_path / "one.h5"), capture_output=True, text=True)
    assert one.returncode == 0, one.stderr
    parts = [
        subprocess.Popen(
            generate("--out", tmp_path / "two.h5", "--shard", f"{i}/2"),
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    for part in parts:
        _, err = part.communicate(timeout=300)
        assert part.returncode == 0, err
        assert "--merge" in err
    assert not (tmp_path / "two.h5").exists()  # the index waits for the merge
    merged = subprocess.run(
        generate("--out", tmp_path / "two.h5", "--merge"), capture_output=True, text=True
    )
    assert merged.returncode == 0, merged.stderr
    with h5py.File(tmp_path / "one.h5") as a, h5py.File(tmp_path / "two.h5") as b:
        assert sorted(a) == sorted(b)
        for name in a:
            assert np.array_equal(a[name][()], b[name][()]), name
        assert a["states"].shape[0] == 10


def test_bad_parts_and_an_early_merge_are_refused(tmp_path):
    for bad in ("2/2", "1", "a/3", "0/0"):
        done = subprocess.run(
            generate("--out", tmp_path / "x.h5", "--shard", bad), capture_output=True, text=True
        )
        assert done.returncode == 2 and f"--shard is '{bad}'" in done.stderr, done.stderr
    part = subprocess.run(
        generate("--out", tmp_path / "y.h5", "--shard", "0/2"), capture_output=True, text=True
    )
    assert part.returncode == 0, part.stderr
    early = subprocess.run(
        generate("--out", tmp_path / "y.h5", "--merge"), capture_output=True, text=True
    )
    assert early.returncode == 1 and "2 of 4 shard(s) missing" in early.stderr, early.stderr
