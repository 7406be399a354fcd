"""Every exact and sampled answer of the command line is what tests/reference/outputs.json
recorded (tests/reference.py): a refactor changes no number beyond an ulp or two, no strategy
and no written file."""

import json

from reference import STORE, differences, outputs


def test_the_answers_are_the_recorded_ones(tmp_path):
    want = json.loads(STORE.read_text())
    got = outputs(tmp_path)
    assert set(got) == set(want)
    found = [d for name in want for d in differences(want[name], got[name], name)]
    assert not found, "\n".join(found[:40])


def test_the_comparison_can_fail():
    assert differences({"a": 1.0, "b": ["x"]}, {"a": 1.0, "b": ["x"], "c": 2}) == []
    assert differences({"a": 1.0}, {"a": 1.0 + 2**-48})       # 16 ulps
    assert not differences({"a": 1.0}, {"a": 1.0 + 2**-52})   # one ulp
    assert differences({"a": "easy"}, {"a": "comfort"})
    assert differences({"a": [1.0, 2.0]}, {"a": [1.0]})
    assert differences({"a": 1.0}, {})
