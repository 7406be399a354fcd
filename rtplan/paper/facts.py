"""What Yuan et al. (2021), Section 4, report about the learned strategy pi*', as data.

Each entry of :data:`POLICY_FACTS`: (reward set, PwD state, action), from the Results text:
"the optimal actions suggested for state s = [NR, Neg, No] with R1 and R2 were both a6,
comforting"; "When the PwD feel confused (e.g., s = [NR, Pos, Yes]), the RL agent with R1 and
R2 both suggested to take action a4, repeating"; "The RL agent with R1 suggested to take action
a0 ... when the PwD in a state of s = [RR, Neu, No]"; "the RL agent with R2 would take action a2
when the PwD in state s = [RR, Neu, No] or [NR, Pos, No]" (actions 0-indexed there: a0 = easy,
a2 = difficult).

The same sentence gives R1 "a1" (moderate) at [NR, Pos, No]; Table 2, which logs the R1
strategy, takes easy there (steps 7, 25 and 40). Table 2 decides: its state -> action pairs are
facts too (:func:`rtplan.paper.fidelity.table2_facts` reads them from the bundled log), and the
sentence's R1 half is not.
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

# The states where R1's and R2's strategies differ. The paper: "There were 3 states, [NR, Neu,
# Yes], [RR, Neu, No], and [RR, Pos, No], where the RL agent suggested different actions", and
# next the two where it says what each does, [RR, Neu, No] and [NR, Pos, No]: four states named
# in all. The calibration lets these differ and requires agreement elsewhere:
# * RR-Neu-No and NR-Pos-No: the facts above make them differ;
# * RR-Pos-No, from the first sentence (R1 moderate in Table 2; R2 values a relevant answer to a
#   difficult prompt at 10, and a PwD there answers relevantly most often);
# * IR-Pos-No, named by neither: R2's "difficult" at NR-Pos-No carries over to IR-Pos-No, where
#   a relevant answer is likelier (the relevance carry is >= 0), while Table 2 has R1 take easy
#   there. Calibrating with the four named states instead fails exactly there (the best point
#   found leaves IR-Pos-No 0.05 short of agreement);
# * NR-Neu-Yes, from the first sentence, is left out to stay within four: a confused PwD who
#   gave no answer, where both reward sets clarify (Table 2: explain).
DIFFERING = ("RR-Neu-No", "NR-Pos-No", "RR-Pos-No", "IR-Pos-No")
