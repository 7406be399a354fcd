"""Every exact and sampled answer of the command line is what tests/reference/outputs.json
recorded (tests/reference.py): a refactor changes no number beyond an ulp or two (beyond
1e-9 of it under other versions of the numerical libraries), no strategy and no written
file's text."""


from reference import DRIFT, differences, outputs, recorded


def test_the_answers_are_the_recorded_ones(tmp_path):
    want, drift = recorded()
    got = outputs(tmp_path)
    assert set(got) == set(want)
    found = [d for name in want for d in differences(want[name], got[name], name, drift)]
    assert not found, "\n".join(found[:40])


def test_the_comparison_can_fail():
    assert differences({"a": 1.0, "b": ["x"]}, {"a": 1.0, "b": ["x"], "c": 2}) == []
    assert differences({"a": 1.0}, {"a": 1.0 + 2**-48})       # 16 ulps
    assert not differences({"a": 1.0}, {"a": 1.0 + 2**-52})   # one ulp
    assert differences({"a": "easy"}, {"a": "comfort"})
    assert differences({"a": [1.0, 2.0]}, {"a": [1.0]})
    assert differences({"a": 1.0}, {})
    assert not differences({"a": 2.0}, {"a": 2.0 + 1e-10}, drift=DRIFT)
    assert differences({"a": 2.0}, {"a": 2.0 + 1e-8}, drift=DRIFT)
    assert differences({"a": 1e-12}, {"a": 2e-9}, drift=DRIFT)


def test_a_file_digest_sees_its_text_and_its_numbers(tmp_path):
    from reference import digest
    path = tmp_path / "m.drn"
    texts = ["s1 R2 0.5 : 3 1e-3\n", "s1 R2 0.5 : 3 1e-3 \n", "s1 R2 0.5 : 1e-3 3\n",
             "s1 R2 0.5000001 : 3 1e-3\n", "s2 R2 0.5 : 3 1e-3\n"]
    digests = []
    for text in texts:
        path.write_text(text)
        digests.append(digest(str(path)))
    assert digests[0]["numbers"][0] == 3
    for other in digests[1:]:
        assert differences(digests[0], other, drift=DRIFT)
    path.write_text("s1 R2 0.5000000000001 : 3 1e-3\n")
    assert not differences(digests[0], digest(str(path)), drift=DRIFT)
