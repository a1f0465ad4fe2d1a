"""The headline tables of the READMEs, made from committed records only: the model cards under
``models/``, the evaluation records and the experiment reports under ``results/``. A README holds
a table between

    <!-- results_tables:NAME -->
    <!-- /results_tables -->

``rosrun rope_bringup results_tables --write`` fills every such block from the records,
``--check`` exits 1 naming each block that differs (the tests run it), and ``NAME`` prints one."""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[5]
BLOCK = re.compile(r"(<!-- results_tables:(\w+) -->\n)(.*?)(<!-- /results_tables -->)", re.S)


def _card(name: str) -> dict:
    return json.loads((ROOT / "models" / f"{name}.json").read_text())


def models_table() -> str:
    rows = ["| model | network | trained on | epochs | validation |", "|---|---|---|---|---|"]
    for name in ("perception_cpu", "perception_c2f_cpu", "perception_direct_cpu"):
        card = _card(name)
        m = card["metrics"]
        network = f"{card['config']['kind']}, `{card['config']['preset']}`"
        if card["config"]["kind"] == "dense":
            network += f", heads `{card['config']['dense_head']}`, read by "
            network += f"`{card['config']['trace_decoder']}`"
        renders = "plain and real-domain" if card["data"].get("extra_data") else "plain"
        validation = (
            f"RMS {1000 * m['val_rms_m']:.1f} mm on {card['data']['validation_images']} images"
        )
        if card["config"]["kind"] == "dense":
            # In training the validation read the maps by the config's decoder of then; the
            # shipped decoder's figure is results/perception/validation_NAME.json.
            shipped = json.loads(
                (ROOT / "results" / "perception" / f"validation_{name}.json").read_text()
            )
            validation = (
                f"RMS {1000 * shipped['rms_m']:.1f} mm on {shipped['images']} images "
                f"(read by `{shipped['trace_decoder']}`)"
            )
        rows.append(
            f"| `{name}.pt` | {network} | "
            f"{card['data']['train_images']} {renders} renders | {m['epoch']} | {validation} |"
        )
    card = _card("perception_real_cpu")
    images = sum(part["images"] for part in card["data"])
    rows.append(
        f"| `perception_real_cpu.pt` | {card['config']['kind']}, `{card['config']['preset']}`, "
        f"finetuned without labels | {images} real-domain frames and photos | "
        f"{card['final']['epoch']} | no labels: not measured in training |"
    )
    card = _card("dynamics_cpu")
    m = card["metrics"]
    rows.append(
        f"| `dynamics_cpu.pt` | {card['config']['model']}, {card['config']['hidden']} units | "
        f"{card['data']['sequences']} sequences of {card['data']['steps']} actions | "
        f"{m['epoch']} | "
        f"1-step average deviation {1000 * m['val_one_step_avg_dev_m']:.2f} mm, "
        f"50-step {1000 * m['val_rollout_50_avg_dev_m']:.1f} mm |"
    )
    return "\n".join(rows) + "\n"


def perception_table() -> str:
    """Table I on the 1 000 test images of an unused seed (results/perception/test_*.json)."""
    rows = [
        "| model | test images | RMS | mean deviation | off the rope | rope missed | length |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, label in (
        ("perception_cpu", "`perception_cpu.pt` (dense)"),
        ("perception_cpu_sym8", "`perception_cpu.pt` (dense), median of 8 symmetries"),
        ("perception_c2f_cpu", "`perception_c2f_cpu.pt` (coarse to fine)"),
        ("perception_c2f_cpu_sym8", "`perception_c2f_cpu.pt`, median of 8 symmetries"),
        ("perception_direct_cpu", "`perception_direct_cpu.pt` (direct regression)"),
    ):
        r = json.loads((ROOT / "results" / "perception" / f"test_{name}.json").read_text())
        rows.append(
            f"| {label} | {r['images']} | {1000 * r['rms_m']:.1f} mm | "
            f"{1000 * r['mean_dev_m']:.1f} mm | {1000 * r['off_rope_m']:.1f} mm | "
            f"{1000 * r['missed_m']:.1f} mm | {r['length_ratio_median']:.2f} |"
        )
    return "\n".join(rows) + "\n"


FRESH_MODELS = (
    ("perception_cpu", "`perception_cpu.pt` (dense)"),
    ("perception_c2f_cpu", "`perception_c2f_cpu.pt` (coarse to fine, the paper's network)"),
    ("perception_direct_cpu", "`perception_direct_cpu.pt` (direct regression)"),
)


def perception_fresh_table() -> str:
    """Table I split by how often the true rope crosses itself, one pass, on the 1 000 fresh
    images of each domain (results/perception/fresh_MODEL_SPLIT.json)."""
    rows = [
        "| model | domain | images | RMS | no crossing | 1 crossing | 2 crossings | 3 or more |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for split, domain in (("fresh", "plain, seed 7101"), ("real", "real, seed 7102")):
        for name, label in FRESH_MODELS:
            r = json.loads(
                (ROOT / "results" / "perception" / f"fresh_{name}_{split}.json").read_text()
            )
            groups = {g["crossings"]: g for g in r["by_crossings"]}
            cells = [
                f"{1000 * groups[k]['rms_m']:.1f} mm ({groups[k]['images']})"
                if k in groups
                else "-"
                for k in ("0", "1", "2", "3+")
            ]
            rows.append(
                f"| {label} | {domain} | {r['images']} | **{1000 * r['rms_m']:.1f} mm** | "
                + " | ".join(cells)
                + " |"
            )
    return "\n".join(rows) + "\n"


EXPERIMENT_LABELS = {"mppi": "MPPI", "random_shooting": "random shooting", "greedy": "greedy"}


def experiment_table(folder: str = "experiment_manipulation") -> str:
    results = json.loads((ROOT / "results" / folder / "results.json").read_text())
    rows = [
        "| method | trials | mean L(0) | mean L(60) | L(60) < 2 cm | reached | planning (s) "
        "| estimate error |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for method, r in results.items():
        reached = r["outcomes"].get("REACHED", 0)
        rows.append(
            f"| {EXPERIMENT_LABELS.get(method, method)} | {r['trials']} | "
            f"{100 * r['mean_L0_m']:.1f} cm | {100 * r['mean_L60_m']:.2f} cm | "
            f"{100 * r['share_L60_below_2cm']:.0f} % | {reached} of {r['trials']} | "
            f"{r['mean_planning_time_s']:.2f} | {100 * r['mean_median_estimate_error_m']:.2f} cm |"
        )
    return "\n".join(rows) + "\n"


TABLES = {
    "models": models_table,
    "perception": perception_table,
    "perception_fresh": perception_fresh_table,
    "experiment": experiment_table,
}


def readmes() -> list[pathlib.Path]:
    return sorted([ROOT / "README.md", *ROOT.glob("catkin_ws/src/*/README.md")])


def filled(text: str) -> str:
    def fill(match: re.Match) -> str:
        name = match.group(2)
        if name not in TABLES:
            raise KeyError(f"results_tables:{name}: no such table; known: {sorted(TABLES)}")
        return match.group(1) + TABLES[name]() + match.group(4)

    return BLOCK.sub(fill, text)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="results_tables", description=__doc__.split("\n")[0])
    parser.add_argument("table", nargs="?", choices=sorted(TABLES), help="print one table")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--write", action="store_true", help="fill every README's blocks")
    mode.add_argument("--check", action="store_true", help="exit 1 if a README's block differs")
    args = parser.parse_args(argv)
    if args.table:
        print(TABLES[args.table](), end="")
        return 0
    if not (args.write or args.check):
        parser.error("give a TABLE, --write or --check")
    stale = []
    for path in readmes():
        text = path.read_text()
        try:
            new = filled(text)
        except (KeyError, OSError, ValueError) as error:
            print(f"results_tables: {path.relative_to(ROOT)}: {error}", file=sys.stderr)
            return 1
        if new != text:
            stale.append(str(path.relative_to(ROOT)))
            if args.write:
                path.write_text(new)
    if args.check and stale:
        print(f"results_tables: out of date in {', '.join(stale)}; run --write", file=sys.stderr)
        return 1
    print(f"results_tables: {'wrote' if args.write else 'checked'} {len(readmes())} READMEs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
