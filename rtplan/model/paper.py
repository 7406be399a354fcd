"""What Yuan et al. (2021), Section 4, report about the learned strategy pi*', as data.

Each entry: (reward set, PwD state, action), from the Results text: "the optimal actions
suggested for state s = [NR, Neg, No] with R1 and R2 were both a6, comforting"; "When the PwD
feel confused (e.g., s = [NR, Pos, Yes]), the RL agent with R1 and R2 both suggested to take
action a4, repeating"; "The RL agent with R1 suggested to take action a0 ... when the PwD in a
state of s = [RR, Neu, No]"; "the RL agent with R2 would take action a2 when the PwD in state
s = [RR, Neu, No] or [NR, Pos, No]" (actions 0-indexed there: a0 = easy, a2 = difficult).
The text is inconsistent about which other states differ between R1 and R2; only these facts
are consistent across the paper.
"""

POLICY_FACTS = (
    ("R1", "NR-Neg-No", "comfort"),
    ("R2", "NR-Neg-No", "comfort"),
    ("R1", "NR-Pos-Yes", "repeat"),
    ("R2", "NR-Pos-Yes", "repeat"),
    ("R1", "RR-Neu-No", "easy"),
    ("R2", "RR-Neu-No", "difficult"),
    ("R2", "NR-Pos-No", "difficult"),
)

# From the sentence the paper contradicts elsewhere ("R1 suggested ... a1 when the PwD in a state
# of ... [NR, Pos, No]", i.e. moderate): a secondary calibration goal, not a requirement.
POLICY_FACTS_UNCERTAIN = (
    ("R1", "NR-Pos-No", "moderate"),
)
