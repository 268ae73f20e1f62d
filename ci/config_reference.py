"""docs/configuration.md's reference tables, made from the code: every ``.moe_guide(...)`` key (the section's FIELDS),
every method (rllib_moeguide.methods) and every ``.fast_path(...)`` argument (its docstring).

    python ci/config_reference.py            # print them
    python ci/config_reference.py --write    # replace the block between the <!-- config-reference --> markers
"""

import inspect
import os
import re
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "ci"))
import doc_blocks  # noqa: E402

NAME = "config-reference"


def _cell(text) -> str:
    """A value or help line as one Markdown table cell (reST roles and literals of docstrings made Markdown)."""
    text = " ".join(str(text).split())
    text = re.sub(r":\w+:`~?([\w.]+)`", lambda m: f"`{m.group(1)}`", text).replace("``", "`")
    return text.replace("|", "\\|")


def moe_guide_rows() -> list[str]:
    from rllib_moeguide.rllib.section import FIELDS

    lines = ["### `.moe_guide(...)`", "", "| key | default | what it sets |", "|---|---|---|"]
    for name, field in FIELDS.items():
        lines.append(f"| `{name}` | `{field.default!r}` | {_cell(field.help)} |")
    return lines


def method_rows() -> list[str]:
    from rllib_moeguide.methods import get_method, method_names

    lines = [
        "### Methods (`method=`)",
        "",
        '| method | reward | intrinsic reward | env reward\'s weight | β decays | `pretrain_steps="auto"` '
        "pretrains | default β₀ | algorithms |",
        "|---|---|---|---:|---|---|---:|---|",
    ]
    for name in method_names():
        m = get_method(name)
        pretrains = "always (it is its pretraining)" if m.must_pretrain else "yes" if m.pretrains_by_default else "no"
        lines.append(
            f"| `{m.name}` | {_cell(m.summary)} | {m.intrinsic or '–'} | {m.env_weight:g} | "
            f"{'yes' if m.decays else 'no'} "
            f"| {pretrains} | {m.default_beta0:g} | {', '.join(m.algorithms)} |"
        )
    return lines


def fast_path_rows() -> list[str]:
    from rllib_moeguide.rllib.sac import MoEGuideConfig

    doc = inspect.getdoc(MoEGuideConfig.fast_path)
    args = doc.split("Args:", 1)[1]
    entries = re.findall(r"^    (\w+): (.*?)(?=^    \w+: |\Z)", args, re.S | re.M)
    defaults = MoEGuideConfig()
    lines = ["### `.fast_path(...)` (SAC)", "", "| argument | default | what it sets |", "|---|---|---|"]
    for name, text in entries:
        text = text.split("\n\n", 1)[0]  # the argument's own paragraph
        default = getattr(defaults, {"learner": "sac_learner"}.get(name, f"fast_{name}"), getattr(defaults, name, None))
        lines.append(f"| `{name}` | `{default!r}` | {_cell(text)} |")
    return lines


def table_lines() -> list[str]:
    return moe_guide_rows() + [""] + method_rows() + [""] + fast_path_rows()


def written() -> dict[str, list[str]]:
    """The tables as each page holding them has them (path -> lines)."""
    return doc_blocks.read_all(NAME)


if __name__ == "__main__":
    sys.exit(doc_blocks.main(__doc__.split("\n\n")[0], NAME, table_lines))
