"""The demo's commands are ones its tools accept: run_trial and analyze_trials parse the arguments
the demo gives them (the demo itself needs the whole stack; scripts/demo runs it)."""

import pathlib

from rope_bringup import demo, trial_analysis, trial_runner


def test_run_trial_accepts_the_demos_trial():
    module, *argv = demo.trial_arguments(pathlib.Path("/tmp/run"), 3, 20)
    assert module == "rope_bringup.trial_runner"
    args = trial_runner.run_parser().parse_args(argv)
    assert (args.start_seed, args.steps) == (3, 20)
    assert args.goal_state == "/tmp/run/goal.json" and args.bag == "/tmp/run/trial.bag"


def test_analyze_trials_accepts_the_demos_analysis():
    module, *argv = demo.analysis_arguments(pathlib.Path("/tmp/run"))
    assert module == "rope_bringup.trial_analysis"
    args = trial_analysis.analyze_parser().parse_args(argv)
    assert args.bags == ["/tmp/run/trial.bag"] and args.plot == "/tmp/run/l_of_t.png"
