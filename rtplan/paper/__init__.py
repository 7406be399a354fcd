"""The paper rtplan builds on (Yuan, Zhang, Bilal, Zhao, ICSR 2021): its reported facts
(:mod:`.facts`), how far a model reproduces them (:mod:`.fidelity`), and its figures drawn
from a comparison (:mod:`.figures`)."""
