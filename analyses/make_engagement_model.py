"""Write ``models/engagement_fatigue.toml``: the second bundled model, of another shape than the
paper's (engagement x fatigue, five actions), as explicit tables.

The tables come from the small construction below, each factor on its own (the next state's
levels are drawn independently given the state and the action). It is an illustration for
researchers of what a model file can say, not a clinical claim: every number is an assumption.

    python analyses/make_engagement_model.py            # rewrite the model file
    python analyses/make_engagement_model.py --check    # exit 1 if the file is not what it writes
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parent.parent / "models" / "engagement_fatigue.toml"
ENGAGEMENT = ("Low", "Mid", "High")
FATIGUE = ("Fresh", "Tiring", "Exhausted")
ACTIONS = ("open_question", "yes_no_question", "show_photo", "praise", "pause")
# drive of each action towards higher engagement, when the PwD is disengaged (Low) and when not
DRIVE_LOW = {"open_question": -0.8, "yes_no_question": 0.2, "show_photo": 1.0, "praise": 0.0,
             "pause": -0.3}
DRIVE = {"open_question": 0.9, "yes_no_question": 0.3, "show_photo": 0.4, "praise": 0.5,
         "pause": -0.4}
# effort of each action: more effort tires, a pause rests
EFFORT = {"open_question": 0.7, "yes_no_question": 0.3, "show_photo": 0.4, "praise": 0.1,
          "pause": -1.2}
CARRY, TIRED_DRAG, CUT = 1.2, 0.7, 1.0
# memory-trigger kinds: what each adds to the engagement drive (when disengaged, and when not)
# and to every action's effort; a photograph is the reference
KINDS = {"photo": (0.0, 0.0, 0.0), "music": (0.8, -0.2, -0.3), "video": (-0.4, 0.5, 0.35)}
CHANGE_TO = {"photo": "Mid-Tiring", "music": "Mid-Fresh", "video": "High-Tiring"}


def sigmoid(z: float) -> float:
    # math.exp, not numpy's: numpy's vectorised exp rounds differently from one release to
    # the next, and the file must come out the same under any
    return 1.0 / (1.0 + math.exp(-z))


def engagement_row(action: str, e: int, f: int, kind: str) -> np.ndarray:
    """Ordered logit over Low < Mid < High with drive z."""
    low, other, _ = KINDS[kind]
    z = CARRY * (e - 1) + (DRIVE_LOW if e == 0 else DRIVE)[action] - TIRED_DRAG * f \
        + (low if e == 0 else other)
    at_least_mid, high = sigmoid(z + CUT), sigmoid(z - CUT)
    return np.array([1.0 - at_least_mid, at_least_mid - high, high])


def fatigue_row(action: str, f: int, kind: str) -> np.ndarray:
    """One level up with sigmoid(2 effort - 1.5), one down with sigmoid(-2 effort - 1.5); at the
    ends the move that cannot happen stays."""
    effort = EFFORT[action] + KINDS[kind][2]
    up, down = sigmoid(2 * effort - 1.5), sigmoid(-2 * effort - 1.5)
    row = np.zeros(3)
    row[min(f + 1, 2)] += up
    row[max(f - 1, 0)] += down
    row[f] += 1.0 - up - down
    return row


def tables(kind: str) -> dict[str, list[list[float]]]:
    out = {}
    for a in ACTIONS:
        rows = []
        for e in range(3):
            for f in range(3):
                joint = np.outer(engagement_row(a, e, f, kind), fatigue_row(a, f, kind)).ravel()
                # a correctly rounded sum: the same in any order, so under any numpy
                joint = joint / math.fsum(joint)
                rows.append([float(p) for p in joint])
        out[a] = rows
    return out


HEADER = '''# A second bundled model, of another shape than the paper's: a PwD observed through
# engagement (Low < Mid < High) and fatigue (Fresh < Tiring < Exhausted), five robot actions.
# AN ILLUSTRATION FOR RESEARCHERS, NOT A CLINICAL CLAIM: every number is an assumption, made to
# show what a model file can say. analyses/make_engagement_model.py writes this file and says how
# the tables are made (each factor drawn on its own: engagement by an ordered logit whose drive
# depends on the action, on whether the PwD is disengaged and on fatigue; fatigue one level up
# or down with the action's effort; a pause rests).
#
# What it shows: factors and their levels ([space]); memory triggers of three kinds, the robot
# choosing which to offer ([kinds]: music engages a disengaged PwD and tires less, a video
# engages an engaged one and tires more); rules over the factors ([rules]: the bad moments,
# the good ones, a named condition and the clinician rule); reward terms of the three kinds
# ([rewards]: per level, per action and level, an explicit table).
'''


def model_text() -> str:
    q = lambda s: f'"{s}"'  # noqa: E731
    states = [f"{e}-{f}" for e in ENGAGEMENT for f in FATIGUE]
    whole = [f"{s}-{k}" for k in KINDS for s in states]
    lines = [HEADER, "[model]", 'name = "engagement_fatigue"',
             'description = "Illustration: a PwD seen through engagement and fatigue, five '
             'robot actions (assumed numbers, not a clinical claim)"', "",
             "[space]",
             "# the states are the product, first factor slowest: Low-Fresh, Low-Tiring, ...",
             f"factors = {{engagement = [{', '.join(map(q, ENGAGEMENT))}], "
             f"fatigue = [{', '.join(map(q, FATIGUE))}]}}",
             'initial = "Mid-Fresh"',
             "# after a change of trigger the PwD restarts at the kind's change_to ([kinds])",
             f"actions = [{', '.join(map(q, ACTIONS))}]",
             'forced_action = "choice"', "",
             "[rules]",
             "# a bad moment: disengaged or exhausted; after two in a row the PwD is offered the",
             "# choice to stop, go on, or change the photo",
             'bad = "engagement = Low or fatigue = Exhausted"',
             '# counted after each action (the good-moment measure, "good")',
             'good = "engagement = High"',
             'tired = "fatigue in {Tiring, Exhausted}"',
             "# what a facilitator might do: rest an exhausted PwD, show a photo to a disengaged",
             "# one, otherwise ask an open question",
             'clinician = [{when = "fatigue = Exhausted", do = "pause"},',
             '             {when = "engagement = Low", do = "show_photo"},',
             '             {do = "open_question"}]', ""]
    lines += ["[kinds]", f"names = [{', '.join(map(q, KINDS))}]",
              "# at a change the robot chooses which kind to offer with the choice",
              'next = "robot"', 'first = "photo"', ""]
    for kind in KINDS:
        lines += [f"[kinds.{kind}]", f"change_to = {q(CHANGE_TO[kind])}", ""]
        for a, rows in tables(kind).items():
            lines.append(f"[kinds.{kind}.transitions.table.{a}]")
            lines += [f"{q(s)} = [" + ", ".join(repr(p) for p in row) + "]"
                      for s, row in zip(states, rows, strict=True)]
            lines.append("")
    lines += ["[choice]", "stop = 0.25", "continue = 0.5", "change = 0.25", "",
              "[rewards]",
              "# per level of the next state, in every reward set",
              "fatigue = {Fresh = 1.0, Tiring = 0.0, Exhausted = -3.0}",
              "stop_reward = 0.0",
              'default = "standard"', "",
              "# engagement has both kinds of term, so its levels go in its own table (TOML",
              "# cannot extend an inline table) and its reward sets below it",
              "[rewards.engagement]", "Low = -2.0", "Mid = 1.0", "High = 3.0", "",
              "# per action and level: an open question that gets the PwD engaged counts more",
              "[rewards.engagement.standard]",
              "open_question = {Low = -1.0, Mid = 0.5, High = 2.0}",
              "other = {Low = 0.0, Mid = 0.0, High = 0.5}", "",
              "# an explicit R(action, next state) table: a gentler set that rewards rest",
              "[rewards.table.gentle]",
              "# (one number per state of the model: the factors' states under each kind)",
              "pause = [" + ", ".join("0.5" for _ in whole) + "]",
              "other = [" + ", ".join("0.0" for _ in whole) + "]", "",
              "[episode]", "max_rounds = 30", "max_triggers = 5", "choice_after = 2",
              "gamma = 0.95", ""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only compare with the file")
    args = parser.parse_args(argv)
    text = model_text()
    if args.check:
        same = OUT.read_text(encoding="utf-8") == text
        print(f"{OUT}: {'as written' if same else 'DIFFERS from what this script writes'}")
        return 0 if same else 1
    OUT.write_text(text, encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
