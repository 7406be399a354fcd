"""Session logs: the paper's Table 2 read as one, its likelihood under the bundled model, and
every fault of a malformed log named with its line and kind."""

import math
import re

import pytest
from helpers import BUNDLED

from rtplan import ModelError, load_model
from rtplan.data.log import log_likelihood, read_log
from rtplan.model import bundled_models

TABLE2 = bundled_models()["yuan2021"].parent / "yuan2021_table2.csv"


def test_table2_is_a_session_log():
    model = load_model(BUNDLED)
    log = read_log(TABLE2, model)
    assert log.step.tolist() == list(range(51)) and set(log.session.tolist()) == {0}
    choice = log.action == model.n_actions
    assert log.step[choice].tolist() == [4] and log.k[choice].tolist() == [2]
    assert log.trigger[:5].tolist() == [1] * 5 and set(log.trigger[5:].tolist()) == {2}
    assert (log.next_state[:-1] == log.state[1:]).all() and log.next_state[-1] == -1


def test_its_likelihood_under_the_bundled_model():
    model = load_model(BUNDLED)
    log = read_log(TABLE2, model)
    # written out row by row, apart from the vectorised sum
    by_hand = 0.0
    for s, a, o, t in zip(log.state, log.action, log.outcome, log.next_state, strict=True):
        if a == model.n_actions:
            by_hand += math.log(model.choice[s, o])
        elif t >= 0:
            by_hand += math.log(model.transitions[a, s, t])
    assert log_likelihood(model, log) == pytest.approx(by_hand, abs=1e-12)
    # the number the model file's header states (rounded there to 2 decimals)
    stated = re.search(r"log-likelihood of Table 2: (-?[\d.]+)", BUNDLED.read_text())
    assert stated is not None
    assert log_likelihood(model, log) == pytest.approx(float(stated[1]), abs=0.005)


GOOD = TABLE2.read_text()


@pytest.mark.parametrize("old, new, line, kind", [
    ("0,3,1,NR-Pos-Yes,repeat", "0,3,1,NR-Pos-Yes,sing", 8, "unknown action"),
    ("0,1,1,NR-Neu-No,easy,,NR-Pos-No,", "0,1,1,XX-Neu-No,easy,,NR-Pos-No,", 6, "unknown state"),
    ("0,6,2,NR-Pos-Yes", "0,7,2,NR-Pos-Yes", 11, "bad step"),
    ("0,2,1,NR-Pos-No,easy,,NR-Pos-Yes,", "0,2,1,NR-Pos-No,easy,,RR-Pos-Yes,", 8,
     "bad next_state"),
    ("0,4,1,RR-Pos-Yes,choice,change", "0,4,1,RR-Pos-Yes,choice,maybe", 9, "bad outcome"),
    ("0,3,1,NR-Pos-Yes,repeat,,", "0,3,1,NR-Pos-Yes,choice,continue,", 8, "bad choice"),
    ("0,5,2,NR-Neu-No", "0,5,1,NR-Neu-No", 10, "bad trigger"),
    ("0,0,1,NR-Neu-No,easy,,NR-Neu-No,", "0,0,1,NR-Neu-No,easy,,NR-Neu-No,x", 5, "bad number"),
    ("0,0,1,NR-Neu-No,easy,,NR-Neu-No,", "0,0,1,NR-Neu-No,easy,,NR-Neu-No", 5, "bad row"),
])
def test_malformed_logs(tmp_path, old, new, line, kind):
    assert old in GOOD
    path = tmp_path / "log.csv"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(ModelError) as info:
        read_log(path, load_model(BUNDLED))
    assert f"line {line}: {kind}:" in str(info.value), str(info.value)
