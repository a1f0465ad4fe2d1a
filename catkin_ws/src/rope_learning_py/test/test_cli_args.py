"""The evaluation tools' NAME=FILE arguments."""

import argparse

import pytest

from rope_learning.training.cli import named_paths


def parser() -> argparse.ArgumentParser:
    return argparse.ArgumentParser(prog="tool")


def test_named_paths_keeps_the_order_and_splits_at_the_first_equals_sign():
    got = named_paths(["a=x.pt", "b=dir/y=1.pt"], "--model", parser())
    assert got == [("a", "x.pt"), ("b", "dir/y=1.pt")]
    assert named_paths(["runs/m.pt", "c=z.pt"], "--checkpoint", parser(), stem_default=True) == [
        ("m", "runs/m.pt"),
        ("c", "z.pt"),
    ]


@pytest.mark.parametrize(
    "items, message",
    [
        (["x.pt"], "--model is 'x.pt', expected NAME=CHECKPOINT"),
        (["=x.pt"], "--model is '=x.pt', expected NAME=CHECKPOINT"),
        (["a="], "--model is 'a=', expected NAME=CHECKPOINT"),
        (["a=x.pt", "a=y.pt"], "--model: two are named 'a'"),
    ],
)
def test_named_paths_errors_name_the_flag_and_the_item(items, message, capsys):
    with pytest.raises(SystemExit) as stop:
        named_paths(items, "--model", parser(), "NAME=CHECKPOINT")
    assert stop.value.code == 2
    assert message in capsys.readouterr().err


def test_a_bare_path_named_by_its_stem_can_clash_with_a_given_name(capsys):
    with pytest.raises(SystemExit):
        named_paths(["m=a.pt", "runs/m.pt"], "--checkpoint", parser(), stem_default=True)
    assert "two are named 'm'" in capsys.readouterr().err
