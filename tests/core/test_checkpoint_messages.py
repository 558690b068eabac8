"""A file that is no checkpoint gets one line in manipipe's words: never torch's text, never its weights_only hint."""

from __future__ import annotations

import io
import os
import pickle

import pytest
import torch

from manipipe.core.checkpoints import load_torch_file, read_checkpoint, write_checkpoint
from manipipe.core.errors import InputError


class _Payload:
    def __reduce__(self):
        return (os.system, ("touch pwned",))


def _message(path) -> str:
    with pytest.raises(InputError) as caught:
        read_checkpoint(path)
    text = str(caught.value)
    assert "\n" not in text and "weights_only" not in text and "WeightsUnpickler" not in text, text
    return text


def test_missing_file(tmp_path):
    assert _message(tmp_path / "none.ckpt").endswith("none.ckpt: no training checkpoint here (no such file)")


def test_garbage_and_truncated_files(tmp_path):
    garbage = tmp_path / "garbage.ckpt"
    garbage.write_bytes(b"\x00corrupt" * 10)
    assert "not a training checkpoint: the file is truncated or corrupt" in _message(garbage)
    whole = write_checkpoint(tmp_path / "whole.ckpt", {"x": torch.zeros(100)})
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(whole.read_bytes()[: whole.stat().st_size // 2])
    assert "truncated or corrupt" in _message(cut)


def test_a_pickle_with_code_is_refused_unrun(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    for name, save in (("zip.ckpt", lambda f: torch.save({"x": _Payload()}, f)),
                       ("plain2.ckpt", lambda f: pickle.dump({"x": _Payload()}, f, protocol=2))):
        path = tmp_path / name
        with path.open("wb") as handle:
            save(handle)
        text = _message(path)
        assert "holds Python objects that manipipe never writes" in text and "it was not unpickled" in text
    newer = tmp_path / "plain4.ckpt"  # torch's reader stops at protocol 4's framing before any object
    with newer.open("wb") as handle:
        pickle.dump({"x": _Payload()}, handle, protocol=4)
    assert "not a complete torch file" in _message(newer)
    assert not (tmp_path / "pwned").exists()
    assert capfd.readouterr().err == "", "torch's warnings stay quiet"


def test_a_foreign_but_safe_file_is_no_checkpoint(tmp_path):
    path = tmp_path / "tensor.pt"
    buffer = io.BytesIO()
    torch.save([1, 2, 3], buffer)
    path.write_bytes(buffer.getvalue())
    assert "no format 'manipipe.training' header" in _message(path) or "not a manipipe training checkpoint" in \
        _message(path)
    assert load_torch_file(path, what="file") == [1, 2, 3]
