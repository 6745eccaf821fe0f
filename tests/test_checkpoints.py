import pytest
import torch

from rlcourse.checkpoints import CheckpointError, atomic_write_bytes, load_checkpoint, save_checkpoint


def test_weights_round_trip(tmp_path):
    net = torch.nn.Linear(3, 2)
    path = save_checkpoint(net, tmp_path / "sub" / "net.pt")
    other = torch.nn.Linear(3, 2)
    load_checkpoint(path, into=other)
    assert torch.equal(net.weight, other.weight) and torch.equal(net.bias, other.bias)


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(CheckpointError, match="No checkpoint at"):
        load_checkpoint(tmp_path / "nothing.pt")


def test_corrupted_file_is_a_clear_error(tmp_path):
    path = save_checkpoint(torch.nn.Linear(3, 2), tmp_path / "net.pt")
    path.write_bytes(path.read_bytes()[:40])  # truncated, as by a crash of a plain write
    with pytest.raises(CheckpointError, match="corrupted or truncated"):
        load_checkpoint(path)


def test_pickled_objects_are_refused(tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"weights": torch.zeros(1), "code": print}, path)  # a pickled function
    with pytest.raises(CheckpointError, match="not a readable weights-only checkpoint"):
        load_checkpoint(path)


def test_a_checkpoint_of_another_network_says_which_shapes_differ(tmp_path):
    path = save_checkpoint(torch.nn.Linear(3, 2), tmp_path / "net.pt")
    with pytest.raises(CheckpointError, match=r"weight: file \(2, 3\) vs model \(4, 3\)"):
        load_checkpoint(path, into=torch.nn.Linear(3, 4))


def test_atomic_write_leaves_the_old_file_when_writing_fails(tmp_path):
    path = atomic_write_bytes(tmp_path / "x.bin", b"good")

    with pytest.raises(TypeError):
        atomic_write_bytes(path, object())  # cannot be written
    assert path.read_bytes() == b"good"
    assert [p.name for p in tmp_path.iterdir()] == ["x.bin"]  # no temp file left behind
