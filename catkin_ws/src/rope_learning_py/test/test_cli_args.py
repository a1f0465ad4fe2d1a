"""The evaluation tools' NAME=FILE arguments."""

import argparse

import pytest

from rope_learning.training.cli import named_paths

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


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


def test_models_names_a_bare_file_by_its_stem_and_refuses_a_name_twice(capsys):
    from rope_learning.training import cli  # noqa: PLC0415

    p = parser()
    cli.add_model_argument(p, "checkpoint")
    args = p.parse_args(["--model", "runs/a/net.pt", "--model", "b=x.pt"])
    assert cli.models(args, p) == [("net", "runs/a/net.pt"), ("b", "x.pt")]
    twice = p.parse_args(["--model", "net.pt", "--model", "net=y.pt"])
    with pytest.raises(SystemExit) as stop:
        cli.models(twice, p)
    assert stop.value.code == 2 and "two are named 'net'" in capsys.readouterr().err


def test_config_sections_and_out_dir_name_what_is_wrong(tmp_path):
    from rope_learning.training import cli  # noqa: PLC0415

    good = tmp_path / "good.yaml"
    good.write_text("model:\n  preset: cpu\ntraining:\n  epochs: 2\n")
    assert cli.config_sections(str(good), "model", "training", "other") == [
        {"preset": "cpu"},
        {"epochs": 2},
        {},
    ]
    assert cli.config_sections(None, "model") == [{}]
    bad = tmp_path / "bad.yaml"
    bad.write_text("training: [1, 2]\n")
    with pytest.raises(ValueError, match="section 'training' is \\[1, 2\\], not a mapping"):
        cli.config_sections(str(bad), "training")
    made = cli.out_dir(str(tmp_path / "a" / "b"))
    assert made.is_dir()
    with pytest.raises(OSError, match="which is a file"):
        cli.out_dir(str(good))


def test_run_tool_turns_a_runtime_error_into_exit_status_1(capsys):
    from rope_learning.training import cli  # noqa: PLC0415

    def body() -> int:
        raise ValueError("--epochs is -1, expected >= 1")

    assert cli.run_tool("tool", body) == 1
    assert capsys.readouterr().err == "tool: --epochs is -1, expected >= 1\n"
    assert cli.run_tool("tool", lambda: 0) == 0
