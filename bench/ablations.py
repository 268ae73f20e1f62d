"""The ablations at 100k env steps (tune_configs/ablations.yaml): one change per arm against the default recipe.

    python bench/ablations.py [--no-write] [--readme]

The run is pre-registered in bench/RESULTS.md ("Ablations: pre-registration"). Each env's ablation trials are kept with
``python -m rllib_moeguide.tune.keep OUTPUT/ablations bench/ablations_<env>/trials --planned 100000`` as their chunk
ends (the keep refuses a trial short of 100k). This script

* reports each env's kept trials into ``bench/ablations_<env>/`` (``final_per_trial.csv``, ``episodes.csv``, curves,
  the package's final tables: :func:`rllib_moeguide.tune.report.write_report`);
* takes the reference arms the pre-registration reuses from their own reports (HalfCheetah's ER-only and MoE-GUIDE:
  ``bench/reduced_halfcheetah``; Swimmer's MoE-GUIDE: ``bench/reduced_swimmer``; Swimmer's ER-only is rerun, so it
  is among the kept trials);
* writes ``bench/ablations/table.md``: per arm the one change, the hypothesis it tests, the paper's figure at 1M
  where it
  has one, ours (mean ± std over seeds of each trial's last 20 episodes, Σ R_sim per episode beside it) and the two
  pre-registered verdicts -- against ER-only (ahead / within / behind by more than the larger std over seeds) and
  against the env's default MoE-GUIDE arm (kept / lost) -- then one line per hypothesis; an arm without its 3 seeds
  says how many are in and gets no verdict;
* ``bench/ablations/learning_curves_<env>.png`` (each arm's rolling mean over its last 10 episodes, mean ± std over
  seeds), the section "ablations" of ``bench/RESULTS.md`` and, with ``--readme``, README.md's block
  between ``<!-- ablations-table -->`` markers.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import NamedTuple

import pandas as pd

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from reduced_table import cell, plot_arms, verdict  # noqa: E402
from results import write_section  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "ablations")
BUDGET = 100_000
SEEDS = 3
ER, DEFAULT = "ER-only", "MoE-GUIDE"


class Arm(NamedTuple):
    label: str  #: as in tune_configs/ablations.yaml
    change: str  #: the one thing changed against the default recipe
    hypothesis: str  #: which pre-registered hypothesis it tests ("" for the references)
    paper: str = "—"  #: the paper's figure at 1M, where it has one


#: The arms of each env, in the file's order (references first). Paper figures: its appendix tables (mean ± std, 5
#: seeds).
ARMS = {
    "HalfCheetah-v5": (
        Arm(ER, "reference (reduced table)", "", "11217.0 ± 508.1"),
        Arm(
            DEFAULT,
            "reference (reduced table): 10 episodes, gap 5, auto thresholds",
            "",
            "9867.4 ± 907.5 (its Table 8 mapping)",
        ),
        Arm("MoE-GUIDE, 1 demonstration", "1 episode (200 states)", "H1", "— (Ant: l1_g9 4199.4 ± 338.7)"),
        Arm("MoE-GUIDE, gap 25", "every 25th state (400 states)", "H1", "— (Ant: l10_g24 5050.7 ± 225.3)"),
        Arm("MoE-GUIDE, velocities unobserved", "the 9 velocity features never observed", "H2"),
        Arm(
            "MoE-GUIDE, imperfect expert",
            "open-loop tier (return 489.5, 8 % of the sac tier)",
            "H3",
            "10829.2 ± 565.0 (expert 7581.6)",
        ),
        Arm(
            "MoE-GUIDE, decay to 0.05 beta0",
            "β 0.05·β0 at 100k (decay 0.999970043126)",
            "H4",
            "— (0.999996, β_T 0.018: 9377.7 ± 1383.3)",
        ),
        Arm("MoE-GUIDE, decay to 0.9 beta0", "β 0.9·β0 at 100k (decay 0.999998946395)", "H4"),
        Arm("MoE-GUIDE, paper thresholds", "Table 8 l_min 0.1, l_max 0.9, s 100", "H6", "9867.4 ± 907.5"),
        Arm("ER+RND", "the paper's RND baseline (β0 0.01)", "H5", "— (figure only: below ER-only)"),
        Arm("ER+ICM", "the paper's ICM baseline (β0 0.01)", "H5", "— (figure only: below ER-only)"),
        # Issue 59 (tune_configs/ablations_motion.yaml): the failed data arms with the new options, the default stacked.
        Arm(
            "MoE-GUIDE, velocities unobserved, stacked, auto size",
            "velocities unobserved; frame-stacked (k 1, needs full-rate frames), size auto",
            "M1",
        ),
        Arm("MoE-GUIDE, gap 25, stacked, auto size", "gap 25 (pairs of frames 1 step apart); stacked, size auto", "M1"),
        Arm("MoE-GUIDE, 1 demonstration, auto size", "1 episode; size auto", "M1"),
        Arm("MoE-GUIDE, stacked", "full data, frame-stacked (k 1)", "M2"),
        # Issue 59's follow-up (tune_configs/ablations_motion_k2.yaml), chosen after chunk 3's result: no hypothesis.
        Arm(
            "MoE-GUIDE, velocities unobserved, stacked, k 2",
            "velocities unobserved; frame-stacked over 2 env steps (k 2), 4 x 7",
            "post hoc",
        ),
    ),
    "Swimmer-v5": (
        Arm(ER, "reference, rerun with today's code", "", "100.7 ± 38.4"),
        Arm(DEFAULT, "reference (reduced table): 1 episode, gap 5 (200 states), auto thresholds", "", "329.5 ± 1.7"),
        Arm("MoE-GUIDE, gap 25", "every 25th state (40 states)", "H1"),
        Arm("MoE-GUIDE, gap 100", "every 100th state (10 states)", "H1"),
        Arm("MoE-GUIDE, velocities unobserved", "the 5 velocity features never observed", "H2"),
        Arm("MoE-GUIDE, 30 % of features unobserved", "each feature missing in 30 % of the states", "H2"),
        Arm("MoE-GUIDE, imperfect expert", "open-loop-half tier (return 171.8, 50 % of the open-loop tier)", "H3"),
        Arm(
            "MoE-GUIDE, velocities unobserved, stacked",
            "velocities unobserved; frame-stacked (k 1, needs full-rate frames)",
            "M1",
        ),
        Arm("MoE-GUIDE, stacked", "full data, frame-stacked (k 1)", "M2"),
    ),
}
#: The directories of each env's kept trials under bench/: the ablations' and issue 59's reruns.
KEPT = ("ablations_{}", "ablations_motion_{}")
#: Where each env's reused reference arms come from: arm -> report directory under bench/.
REFERENCES = {
    "HalfCheetah-v5": {ER: "reduced_halfcheetah", DEFAULT: "reduced_halfcheetah"},
    "Swimmer-v5": {DEFAULT: "reduced_swimmer"},
}


def _tier_return(spec: str) -> float:
    from rllib_moeguide.demos import read_provenance
    from rllib_moeguide.demos.shipped import shipped_demo_path

    return float(read_provenance(shipped_demo_path(spec))["return_mean"])


#: The imperfect tiers' own returns (their provenance files), for H3's "above that expert's own return".
EXPERT_RETURN = {
    "HalfCheetah-v5": _tier_return("HalfCheetah-v5@open-loop"),
    "Swimmer-v5": _tier_return("Swimmer-v5@open-loop-half"),
}


def key(env: str) -> str:
    return env.split("-")[0].lower()


def report_env(env: str, write: bool) -> pd.DataFrame:
    """Every trial row of ``env``'s arms (kept ablation trials, reported here, plus the reused references)."""
    from rllib_moeguide.tune.report import write_report

    frames = []
    for name in (pattern.format(key(env)) for pattern in KEPT):
        trials_dir = os.path.join(HERE, name, "trials")
        if not (os.path.isdir(trials_dir) and os.listdir(trials_dir)):
            continue
        out = os.path.join(HERE, name)
        if write:
            write_report(trials_dir, out_dir=out, final_episodes=20)
        if os.path.isfile(os.path.join(out, "final_per_trial.csv")):
            frames.append(pd.read_csv(os.path.join(out, "final_per_trial.csv")).assign(source=name))
    for arm, name in REFERENCES[env].items():
        rows = pd.read_csv(os.path.join(HERE, name, "final_per_trial.csv"))
        frames.append(rows[(rows["row"] == arm) & (rows["env"] == env)].assign(source=name))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def episodes_of(env: str) -> pd.DataFrame:
    frames = []
    kept = [pattern.format(key(env)) for pattern in KEPT]
    for name in {*kept, *REFERENCES[env].values()}:
        path = os.path.join(HERE, name, "episodes.csv")
        if os.path.isfile(path):
            frame = pd.read_csv(path)
            if name not in kept:  # a reference report may hold other arms (ER+pretraining) too
                frame = frame[frame["method"].isin([arm for arm, source in REFERENCES[env].items() if source == name])]
            frames.append(frame[frame["env"] == env])
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def judge(rows: pd.DataFrame, arm: str, other: str) -> str | None:
    """The pre-registered rule between two arms with all their seeds in (None otherwise)."""
    a, b = rows[rows["row"] == arm]["final_extrinsic"], rows[rows["row"] == other]["final_extrinsic"]
    if len(a) < SEEDS or len(b) < SEEDS:
        return None
    return verdict(a, b)


def table_for(env: str, rows: pd.DataFrame) -> list[str]:
    """``env``'s table with its per-trial CSVs and learning-curve figure linked as from bench/ablations/."""
    lines = [
        f"**{env}**",
        "",
        "| arm | one change | tests | paper at 1M | ours at 100k | Σ R_sim per episode | vs ER-only | vs default "
        "| per trial |",
        "|---|---|---|---|---:|---:|---|---|---|",
    ]
    for arm in ARMS[env]:
        mine = rows[rows["row"] == arm.label] if len(rows) else rows
        n = len(mine)
        ours = cell(mine["final_extrinsic"]) + ("" if n == SEEDS else f" (n={n})") if n else "not run yet"
        r_sim = cell(mine["final_intrinsic"].dropna()) if n and "final_intrinsic" in mine else "–"
        if arm.label.startswith("ER+") and r_sim != "–":  # RND's / ICM's own bonus, not a similarity reward
            r_sim = f"– (its {arm.label[3:]} bonus: {r_sim})"
        against_er = judge(rows, arm.label, ER) if arm.label != ER else None
        against_default = judge(rows, arm.label, DEFAULT) if arm.label not in (ER, DEFAULT) else None
        kept = None if against_default is None else ("lost" if against_default == "behind" else "kept")
        sources = sorted(set(mine["source"])) if n else []
        per_trial = ", ".join(f"[{name}](../{name}/final_per_trial.csv)" for name in sources) or "–"
        lines.append(
            f"| {arm.label} | {arm.change} | {arm.hypothesis or '—'} | {arm.paper} | {ours} | {r_sim} | "
            f"{against_er or ('—' if arm.label == ER else 'waits for 3 seeds')} | "
            f"{kept or ('—' if arm.label in (ER, DEFAULT) else 'waits for 3 seeds')} | {per_trial} |"
        )
    figure = f"learning_curves_{key(env)}.png"
    lines += ["", f"Learning curves (each arm, mean ± std over seeds 0–2): [{figure}](../ablations/{figure})"]
    return lines


def hypotheses(rows: dict) -> list[str]:
    """One line per pre-registered hypothesis: holds (every check passed), fails (one decided check failed, even if
    others wait) or waits (an arm without its 3 seeds), then the same per body where it rests on two, then what it
    rests on."""
    hc, sw = "HalfCheetah-v5", "Swimmer-v5"

    def vs(env, arm, other):  # (what is compared, the verdict or None)
        return f"{env.split('-')[0]} {arm} vs {other}", judge(rows[env], arm, other)

    def above_expert(env, arm):
        mine = rows[env][rows[env]["row"] == arm]["final_extrinsic"]
        ok = None if len(mine) < SEEDS else bool(mine.mean() > EXPERT_RETURN[env])
        return f"{env.split('-')[0]} {arm} above its expert's {EXPERT_RETURN[env]:.1f}", ok

    def checks(*pairs):  # (text, verdict or bool or None, test of the verdict)
        return [(text, value, None if value is None else test(value)) for (text, value), test in pairs]

    ahead = lambda v: v == "ahead"  # noqa: E731
    h = {
        "H1: fewer and gappier demonstrations still beat ER-only": checks(
            *(
                (vs(env, arm, ER), ahead)
                for env, arm in (
                    (hc, "MoE-GUIDE, 1 demonstration"),
                    (hc, "MoE-GUIDE, gap 25"),
                    (sw, "MoE-GUIDE, gap 25"),
                    (sw, "MoE-GUIDE, gap 100"),
                )
            )
        ),
        "H2: demonstrations without velocities still beat ER-only": checks(
            *(
                (vs(env, arm, ER), ahead)
                for env, arm in (
                    (hc, "MoE-GUIDE, velocities unobserved"),
                    (sw, "MoE-GUIDE, velocities unobserved"),
                    (sw, "MoE-GUIDE, 30 % of features unobserved"),
                )
            )
        ),
        "H3: an imperfect expert's guidance ends above that expert's return and not behind ER-only": checks(
            *(
                (pair, test)
                for env in (hc, sw)
                for pair, test in (
                    (vs(env, "MoE-GUIDE, imperfect expert", ER), lambda v: v != "behind"),
                    (above_expert(env, "MoE-GUIDE, imperfect expert"), bool),
                )
            )
        ),
        "H4: beta decaying too fast loses the lead, too slowly costs extrinsic return": checks(
            (vs(hc, "MoE-GUIDE, decay to 0.05 beta0", ER), lambda v: v != "ahead"),
            (vs(hc, "MoE-GUIDE, decay to 0.9 beta0", DEFAULT), lambda v: v == "behind"),
        ),
        "H5: ER+RND and ER+ICM not ahead of ER-only on HalfCheetah, MoE-GUIDE ahead of both": checks(
            (vs(hc, "ER+RND", ER), lambda v: v != "ahead"),
            (vs(hc, "ER+ICM", ER), lambda v: v != "ahead"),
            (vs(hc, DEFAULT, "ER+RND"), ahead),
            (vs(hc, DEFAULT, "ER+ICM"), ahead),
        ),
        "H6: 'auto' thresholds not behind the paper's hand-set ones": checks(
            (vs(hc, DEFAULT, "MoE-GUIDE, paper thresholds"), lambda v: v != "behind")
        ),
        "M2 (issue 59): frame stacking costs nothing where the velocities are observed (kept against the default)": (
            checks(*((vs(env, "MoE-GUIDE, stacked", DEFAULT), lambda v: v != "behind") for env in (hc, sw)))
        ),
    }

    def state(results):  # every check must pass: one decided failure fails it, however many still wait
        oks = [ok for _, _, ok in results]
        return "fails" if False in oks else "waits" if None in oks else "holds"

    # M1 (issue 59): at least 3 of the 4 failed data arms ahead of ER-only with the new options.
    m1 = [
        vs(env, arm, ER)
        for env, arm in (
            (hc, "MoE-GUIDE, velocities unobserved, stacked, auto size"),
            (hc, "MoE-GUIDE, gap 25, stacked, auto size"),
            (hc, "MoE-GUIDE, 1 demonstration, auto size"),
            (sw, "MoE-GUIDE, velocities unobserved, stacked"),
        )
    ]
    ahead_count = sum(value == "ahead" for _, value in m1)
    undecided = sum(value is None for _, value in m1)
    m1_state = "holds" if ahead_count >= 3 else "fails" if ahead_count + undecided < 3 else "waits"
    m1_line = (
        f"- **M1 (issue 59): with the new options at least 3 of the 4 failed data arms ahead of ER-only**: {m1_state}, "
        f"{ahead_count} of 4 ahead ({'; '.join(f'{text}: {chr(8230) if v is None else v}' for text, v in m1)})"
    )
    lines = []
    for name, results in h.items():
        bodies = {text.split(" ")[0]: None for text, _, _ in results}  # the bodies it rests on, in order
        by_body = [state([r for r in results if r[0].split(" ")[0] == body]) for body in bodies]
        per_body = f"; {', '.join(f'{b} {s}' for b, s in zip(bodies, by_body))}" if len(bodies) > 1 else ""
        detail = "; ".join(f"{text}: {'…' if value is None else value}" for text, value, _ in results)
        lines.append(f"- **{name}**: {state(results)}{per_body} ({detail})")
    return [*lines, m1_line]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--no-write", action="store_true", help="print only (no report, table, figure or RESULTS section)"
    )
    parser.add_argument(
        "--readme",
        action="store_true",
        help="also put the table into README.md between <!-- ablations-table --> markers",
    )
    args = parser.parse_args()

    lines, rows, figures = [], {}, {}
    for env in ARMS:
        rows[env] = report_env(env, write=not args.no_write)
        lines += table_for(env, rows[env]) + [""]
        figures[env] = episodes_of(env)
    lines += ["Hypotheses (pre-registered):", "", *hypotheses(rows)]
    table = "\n".join(lines)
    print(table)
    if args.no_write:
        return 0
    os.makedirs(OUT, exist_ok=True)
    with open(os.path.join(OUT, "table.md"), "w") as handle:
        handle.write(table + "\n")
    for env, episodes in figures.items():
        if len(episodes):
            plot_arms(
                {env: episodes},
                "return",
                os.path.join(OUT, f"learning_curves_{key(env)}.png"),
                envs=[env],
                arms=[arm.label for arm in ARMS[env]],
                ylabel="extrinsic return (last 10 episodes)",
                panel_width=7.5,
                title=f"{env}: ablations at 100k env steps, seeds 0-2 (mean ± std)",
            )
    body = (
        "Each 100k figure: mean ± std over seeds 0–2 of each trial's mean extrinsic return over its last 20 episodes "
        "(episode records); Σ R_sim over the same episodes. Verdicts (pre-registered, 'Ablations: pre-registration'): "
        "against ER-only ahead / behind when the means differ by more than the larger std over seeds; against the "
        "default arm kept unless behind by that much. Paper: last 100 episodes at 1M, 5 seeds, its own experts. "
        "Per-trial figures: `bench/ablations_<env>/final_per_trial.csv`; curves: "
        "`bench/ablations/learning_curves_<env>.png`."
        "\n\n" + table.replace("](../", "](")  # write_section's links are written for bench/
    )
    write_section("ablations", body)
    if args.readme:
        from results import write_readme_block

        write_readme_block("ablations-table", table)
    print("written to", OUT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
