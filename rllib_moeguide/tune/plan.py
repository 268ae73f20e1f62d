"""What a sweep was started with, and whether ``--resume`` (or a new start) may go on in its directory.

The CLI writes :data:`PLAN_FILE` beside Tune's state when a sweep starts: the planned env steps and every trial's
sections, by label, env and seed. ``--resume`` compares it with what the sweep file plans now and refuses a changed
plan (Tune would run the old one), names what changed, and puts a damaged Tune state's backup in place first
(:func:`rllib_moeguide.tune.backup.recover_state`).
"""

from __future__ import annotations

import json
import sys

from rllib_moeguide.tune.storage import is_uri, join, read_text
from rllib_moeguide.tune.sweep import trial_label

__all__ = ["PLAN_FILE", "plan_changes", "start_refusal", "sweep_plan"]


#: The plan a sweep was started with, beside Tune's state: --resume compares it with the file's plan now.
PLAN_FILE = "sweep_plan.json"


def sweep_plan(spec, stop: int) -> dict:
    """The plan of ``spec`` at ``stop`` env steps per trial: JSON-able, compared key by key on --resume."""
    plan = {
        "stop_env_steps": stop,
        "trials": {
            f"{trial_label(t)} | env={t['sections'].get('environment', {}).get('env')} | "
            f"seed={t['sections'].get('debugging', {}).get('seed')}": t["sections"]
            for t in spec.trials
        },
    }
    if spec.algorithm != "sac":  # SAC plans stay as they were before the key existed
        plan["algorithm"] = spec.algorithm
    return plan


def plan_changes(experiment: str, plan: dict) -> list[str]:
    """What differs between the plan stored with the run and ``plan`` (empty: the same; or a run of an older
    version without one)."""
    text = read_text(join(experiment, PLAN_FILE))
    if text is None:
        return []
    old = json.loads(text)
    changes = []
    if old.get("algorithm", "sac") != plan.get("algorithm", "sac"):
        changes.append(f"algorithm {old.get('algorithm', 'sac')} -> {plan.get('algorithm', 'sac')}")
    if old["stop_env_steps"] != plan["stop_env_steps"]:
        changes.append(f"stop_env_steps {old['stop_env_steps']} -> {plan['stop_env_steps']} (with --budget)")
    new_trials = json.loads(json.dumps(plan["trials"], default=repr))
    for name, sections in new_trials.items():
        # Sweeps started before planned_env_steps existed: the key the CLI now adds from stop_env_steps (compared
        # above) is not a change of the file.
        stored = old["trials"].get(name, {}).get("moe_guide", {})
        if "planned_env_steps" not in stored:
            sections.get("moe_guide", {}).pop("planned_env_steps", None)
    added = sorted(set(new_trials) - set(old["trials"]))
    removed = sorted(set(old["trials"]) - set(new_trials))
    edited = sorted(k for k in set(new_trials) & set(old["trials"]) if new_trials[k] != old["trials"][k])
    for what, names in (("added", added), ("removed", removed), ("changed", edited)):
        if names:
            changes.append(f"{what}: {names[:3]}" + (f" and {len(names) - 3} more" if len(names) > 3 else ""))
    return changes


def start_refusal(tune, experiment: str, plan: dict, resume: bool) -> str | None:
    """Why the sweep at ``experiment`` may not be started (or resumed) as asked, or None. A resume whose Tune state
    is damaged gets its backup put in place first (:func:`rllib_moeguide.tune.backup.recover_state`, said in one
    line)."""
    if resume and not tune.Tuner.can_restore(experiment):
        return f"--resume: no restorable sweep at {experiment} (run without --resume first)"
    if resume and not is_uri(experiment):
        from rllib_moeguide.tune.backup import recover_state

        ok, said = recover_state(experiment)  # a damaged Tune state: replaced by its backup, or refused
        if not ok:
            return said
        if said:
            print(f"warning: {said}", file=sys.stderr, flush=True)
    if not resume and tune.Tuner.can_restore(experiment):  # Tune would add the new trials to the old run's directory
        return f"{experiment} holds a sweep already: continue it with --resume, or give another --output (or name)"
    changed = plan_changes(experiment, plan) if resume else None
    if changed:
        return (
            f"--resume: the sweep at {experiment} was started with another plan: {'; '.join(changed)}. Tune would "
            "run the old plan; restore the file as it was, or start the new plan in another --output"
        )
    return None
