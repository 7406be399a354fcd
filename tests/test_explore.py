"""``rtplan explore``: the page in headless Chromium (Debian's chromium and chromium-driver,
nothing downloaded) against the command line on the same model, two tabs at once, bad input;
the JSON API fuzzed (never a 5xx, a 4xx names the field)."""

from __future__ import annotations

import csv
import json
import os
import socket
import threading
import time
import urllib.error
import urllib.request

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rtplan.cli.main import main
from rtplan.explore.server import serving
from rtplan.model import load_model


@pytest.fixture(scope="module")
def server():
    """The explorer over the bundled model."""
    with serving(load_model()) as url:
        yield url


@pytest.fixture(scope="module")
def browser():
    os.environ["SE_OFFLINE"] = "true"           # Selenium never fetches a driver
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--window-size=1400,1000"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=options)
    yield driver
    driver.quit()


def request(url: str, body=None, raw: bytes | None = None,
            binary: bool = False) -> tuple[int, object]:
    """The status and the answer: JSON, else text (``binary``: bytes that are not text)."""
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(url, data=data, method="POST" if data is not None else "GET",
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=120) as reply:
            content = reply.read()
            status = reply.status
    except urllib.error.HTTPError as exc:
        content, status = exc.read(), exc.code
    try:
        text = content.decode()
    except UnicodeDecodeError:
        assert binary, content[:20]
        return status, content
    try:
        return status, json.loads(text)
    except ValueError:
        return status, text


def opened(driver, url: str) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait
    driver.get(url)
    WebDriverWait(driver, 30).until(
        lambda d: d.find_element(By.TAG_NAME, "body").get_attribute("data-ready") == "yes")


def settled(driver) -> dict:
    """The page's last answer once no request is on its way, and its edit set."""
    from selenium.webdriver.support.ui import WebDriverWait
    WebDriverWait(driver, 30).until(lambda d: d.execute_script(
        "return JSON.stringify(window.explorer.good) === JSON.stringify(window.explorer.edits)"
        " && document.getElementById('status').textContent.startsWith('solved')"))
    return driver.execute_script("return {answer: window.explorer.answer, "
                                 "edits: window.explorer.good}")


def slide(driver, name: str, steps: int) -> None:
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys
    element = driver.find_element(By.ID, f"range-{name}")
    for _ in range(abs(steps)):
        element.send_keys(Keys.ARROW_RIGHT if steps > 0 else Keys.ARROW_LEFT)


def solved_by_the_command_line(tmp_path, capsys, server, edits, *options) -> dict:
    status, text = request(server + "/api/model-file", {"edits": edits})
    assert status == 200
    path = tmp_path / "edited.toml"
    path.write_text(text)
    capsys.readouterr()
    assert main(["solve", "--exact", "--model", str(path), *options, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_slider_re_solves_as_the_command_line_does(browser, server, tmp_path, capsys):
    from selenium.webdriver.common.by import By
    opened(browser, server)
    first = settled(browser)
    slide(browser, "choice.stop", 5)
    slide(browser, "knobs.rel_easy", -20)
    now = settled(browser)
    assert set(now["edits"]) == {"choice.stop", "knobs.rel_easy"}
    assert now["answer"]["value"] != first["answer"]["value"]
    cli = solved_by_the_command_line(tmp_path, capsys, server, now["edits"])
    assert now["answer"]["value"] == pytest.approx(cli["value"], rel=1e-12)
    assert now["answer"]["p_stop"] == pytest.approx(cli["p_stop"], rel=1e-12)
    shown = browser.find_element(By.ID, "value").text
    assert float(shown) == pytest.approx(cli["value"], rel=1e-5)
    # the strategy map is the optimum's round-1 action in every state and k
    model = load_model(tmp_path / "edited.toml")
    shown_map = now["answer"]["strategy"]["first_round"]
    assert {state: {str(k): a for k, a in enumerate(acts)} for state, acts in shown_map.items()} \
        == cli["policy"]
    cells = browser.find_elements(By.CSS_SELECTOR, "#strategy td.act")
    assert len(cells) == model.n_states * model.episode.choice_after
    # the constrained optimum equals solve --constraint
    browser.find_element(By.ID, "constraint-on").click()
    box = browser.find_element(By.ID, "constraint")
    box.clear()
    bound = round((cli["p_stop_min"] + cli["p_stop"]) / 2, 2)    # one that binds
    box.send_keys(f"{bound}\n")
    bounded = settled(browser)
    assert bounded["answer"]["mixture"] is not None
    cli = solved_by_the_command_line(tmp_path, capsys, server, bounded["edits"],
                                     "--constraint", f'P<={bound} [F "stopped"]')
    assert bounded["answer"]["value"] == pytest.approx(cli["value"], rel=1e-9)
    assert bounded["answer"]["p_stop"] == pytest.approx(cli["constrained"], rel=1e-9)
    browser.find_element(By.ID, "constraint-on").click()
    browser.find_element(By.ID, "reset").click()
    assert settled(browser)["edits"] == {}


def test_the_session_player_steps_as_simulate_logs(browser, server, tmp_path, capsys):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait
    opened(browser, server)
    settled(browser)
    seed = browser.find_element(By.ID, "seed")
    seed.clear()
    seed.send_keys("7")
    browser.find_element(By.ID, "new-session").click()
    WebDriverWait(browser, 30).until(lambda d: d.execute_script(
        "return window.explorer.session !== null && window.explorer.session.seed === 7"))
    steps = browser.execute_script("return window.explorer.session.steps")
    assert main(["simulate", "--sessions", "1", "--seed", "7", "-o", str(tmp_path / "log.csv"),
                 "--quiet"]) == 0
    with open(tmp_path / "log.csv") as f:
        logged = list(csv.DictReader(f))
    assert len(steps) == len(logged)
    for shown, row in zip(steps, logged, strict=True):
        assert shown["state"] == row["state"] and shown["action"] == row["action"]
        assert shown["reward"] == pytest.approx(float(row["reward"]))
    rows = browser.find_elements(By.CSS_SELECTOR, "#session tr[data-step]")
    assert len(rows) == len(steps)
    browser.find_element(By.ID, "step").click()
    assert browser.execute_script("return window.explorer.at") == 1


def test_two_tabs_keep_their_own_models(browser, server):
    opened(browser, server)
    settled(browser)
    first = browser.current_window_handle
    browser.switch_to.new_window("tab")
    opened(browser, server)
    slide(browser, "episode.gamma", -10)
    second = settled(browser)
    browser.switch_to.window(first)
    slide(browser, "choice.stop", 3)
    mine = settled(browser)
    assert set(mine["edits"]) == {"choice.stop"} and set(second["edits"]) == {"episode.gamma"}
    browser.switch_to.window(browser.window_handles[-1])
    assert settled(browser)["answer"]["value"] == second["answer"]["value"]
    browser.close()
    browser.switch_to.window(first)


def test_a_bad_value_shows_a_message_and_keeps_the_last_good_model(browser, server):
    from selenium.webdriver.common.by import By
    opened(browser, server)
    before = settled(browser)
    box = browser.find_element(By.ID, "box-choice.change")
    box.clear()
    box.send_keys("1.5\n")
    message = browser.find_element(By.ID, "message-choice.change")
    from selenium.webdriver.support.ui import WebDriverWait
    WebDriverWait(browser, 30).until(lambda d: message.text != "")
    assert "[0, 1]" in message.text
    after = browser.execute_script("return {answer: window.explorer.answer, "
                                   "edits: window.explorer.good}")
    assert after["edits"] == before["edits"]
    assert after["answer"]["value"] == before["answer"]["value"]
    # choice probabilities that no longer sum to 1 are refused the same way
    stop = browser.find_element(By.ID, "box-choice.stop")
    stop.clear()
    stop.send_keys("0.9\n")
    WebDriverWait(browser, 30).until(lambda d: "negative" in browser.find_element(
        By.ID, "message-choice.stop").text)
    assert browser.execute_script("return window.explorer.good") == before["edits"]


values = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                   st.lists(st.integers(), max_size=3))
names = st.sampled_from(["choice.stop", "choice.change", "episode.gamma", "episode.max_rounds",
                         "rewards.emotion.Neg", "knobs.rel_easy", "knobs.nope", "x"])
bodies = st.one_of(values, st.dictionaries(st.sampled_from(["edits", "constraint", "seed"]),
                                           st.one_of(values, st.dictionaries(names, values,
                                                                             max_size=4)),
                                           max_size=3))


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(path=st.sampled_from(["/api/solve", "/api/session", "/api/model-file",
                             "/api/strategy-file", "/api/drn", "/api/map-png", "/api/pareto",
                             "/api/rule"]), body=bodies)
def test_the_api_answers_bad_requests_with_a_4xx_naming_the_field(server, path, body):
    status, answer = request(server + path, raw=json.dumps(body).encode(), binary=True)
    assert status < 500, (body, answer)
    if status >= 400:
        assert isinstance(answer, dict) and answer["error"]["field"] and answer["error"]["fault"]


def test_the_api_refuses_what_is_not_json_and_unknown_paths(server):
    for raw in (b"{", b"\xff\xfe", b"[1, 2"):
        status, answer = request(server + "/api/solve", raw=raw)
        assert status == 400 and answer["error"]["field"] == "body"
    status, answer = request(server + "/api/nothing")
    assert status == 404 and answer["error"]["field"] == "path"
    status, _ = request(server + "/")
    assert status == 200


def test_without_the_web_extra_the_command_names_it(monkeypatch, capsys):
    import sys
    monkeypatch.setitem(sys.modules, "starlette.applications", None)
    assert main(["explore", "--no-browser", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "[web]" in err


def test_a_bad_port_is_one_line(capsys):
    assert main(["explore", "--port", "70000", "--no-browser"]) == 2
    assert "--port" in capsys.readouterr().err


EDITS = {"choice.stop": 0.4, "episode.max_rounds": 20}


def test_the_downloads_read_back_to_the_pages_numbers(server, tmp_path, capsys):
    """The strategy file under check, the DRN under Storm's own semantics (check --drn) and
    the map's PNG, for an edited model: the page's value and P(stop)."""
    import matplotlib.image
    status, answer = request(server + "/api/solve", {"edits": EDITS})
    assert status == 200
    model = tmp_path / "edited.toml"
    model.write_text(request(server + "/api/model-file", {"edits": EDITS})[1])
    strategy = tmp_path / "strategy.json"
    status, data = request(server + "/api/strategy-file", {"edits": EDITS})
    assert status == 200
    strategy.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["check", "--model", str(model), "--policy", str(strategy), "--json",
                 'P=? [F "stopped"]', 'R{"rounds"}=? [C<=20]']) == 0
    p_stop, rounds = (r["value"] for r in json.loads(capsys.readouterr().out)["results"])
    assert p_stop == pytest.approx(answer["p_stop"], abs=1e-12)
    assert rounds == pytest.approx(answer["expected_rounds"], abs=1e-9)
    drn = tmp_path / "model.drn"
    status, text = request(server + "/api/drn", {"edits": EDITS})
    assert status == 200 and text.startswith("// written by rtplan")
    drn.write_text(text)
    assert main(["check", "--drn", str(drn), "--json",
                 f'R{{"{answer["reward"]}"}}max=? [Cdiscount=0.95]']) == 0
    value = json.loads(capsys.readouterr().out)["results"][0]["value"]
    assert value == pytest.approx(answer["value"], abs=1e-9)
    status, png = request(server + "/api/map-png", {"edits": EDITS}, binary=True)
    assert status == 200 and png[:8] == b"\x89PNG\r\n\x1a\n"
    path = tmp_path / "map.png"
    path.write_bytes(png)
    height, width, _ = matplotlib.image.imread(path).shape
    assert width > 300 and height > 300


def test_a_newer_background_request_of_a_page_cancels_its_older_one(server):
    """Two Pareto fronts asked for by one page: the first, still running, is cancelled (409)
    and the second answers; another page's request at the same time is untouched. The front
    is the library's."""

    from rtplan.explore.api import pareto_of
    answers = {}

    def ask(name, tab, edits):
        answers[name] = request(server + "/api/pareto", {"edits": edits, "tab": tab})

    # the longest session the page allows: a front of seconds, still running when the
    # second request comes
    first = threading.Thread(target=ask, args=("first", "page-a", {"episode.max_rounds": 200}))
    first.start()
    time.sleep(1.0)
    others = [threading.Thread(target=ask, args=("second", "page-a", EDITS)),
              threading.Thread(target=ask, args=("other", "page-b", {}))]
    for t in others:
        t.start()
    for t in (first, *others):
        t.join()
    assert answers["first"][0] == 409 and answers["first"][1]["error"]["field"] == "tab"
    assert answers["second"][0] == 200 and answers["other"][0] == 200
    edited = load_model()
    expected = pareto_of(edited)
    assert answers["other"][1]["vertices"] == expected["vertices"]
    status, answer = request(server + "/api/pareto", {"edits": {}})
    assert status == 400 and answer["error"]["field"] == "tab"


def test_the_page_shows_the_front_and_a_rule_beside_the_map(browser, server):
    """Once they arrive: the front with the strategy shown marked at the page's numbers, and
    a rule within the loss of the optimum (or the best of the deepest size searched)."""
    from selenium.webdriver.support.ui import WebDriverWait
    opened(browser, server)
    WebDriverWait(browser, 120).until(lambda d: d.execute_script(
        "return document.getElementById('pareto').dataset.state === 'done' && "
        "document.getElementById('rule').dataset.state === 'done'"))
    shown = browser.execute_script("return {answer: window.explorer.answer, "
                                   "front: window.explorer.background.pareto.data, "
                                   "rule: window.explorer.background.rule.data, "
                                   "marked: document.getElementById('pareto-current') !== null,"
                                   "text: document.getElementById('rule-text').textContent}")
    answer, front, rule = shown["answer"], shown["front"], shown["rule"]
    assert shown["marked"]
    last = front["vertices"][-1]         # the unconstrained optimum ends the front
    assert last["x"] == pytest.approx(answer["p_stop"], abs=1e-9)
    assert last["y"] == pytest.approx(answer["value"], abs=1e-9)
    assert rule["value"] <= answer["value"] + 1e-9
    assert not rule["within"] or rule["share"] <= rule["loss_allowed"]
    assert shown["text"] == "\n".join(rule["text"]) and rule["text"]


def test_a_model_without_a_family_is_edited_in_its_tables(browser, tmp_path, capsys):
    """A row's entry typed alone leaves a row that does not sum to 1: a message beside it,
    the last good model kept and the typed entry too; a second entry that makes the row whole
    re-solves, as solve --exact does on the model file the page gives."""
    import numpy as np
    from helpers import random_factor_model_text
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait
    path = tmp_path / "tables.toml"
    path.write_text(random_factor_model_text(12, max_states=10, max_rounds=5))
    model = load_model(path)
    P = model.transitions
    a, s = next((a, s) for a in range(P.shape[0]) for s in range(P.shape[1])
                if np.sort(P[a, s])[-2:].min() >= 0.1 or P[a, s].max() >= 0.2)
    order = np.argsort(-P[a, s])
    big, other = int(order[0]), int(order[1])
    names, action = model.state_names, model.actions[a]
    entry = f"transitions.{action}.{names[s]}."
    with serving(model) as url:
        opened(browser, url)
        before = settled(browser)
        Select(browser.find_element(By.ID, "table-action")).select_by_index(a)
        Select(browser.find_element(By.ID, "table-state")).select_by_index(s)
        first = browser.find_element(By.ID, f"box-{entry}{names[big]}")
        first.clear()
        first.send_keys(f"{float(P[a, s, big]) - 0.1!r}\n")
        message = browser.find_element(By.ID, f"message-{entry}{names[big]}")
        WebDriverWait(browser, 30).until(lambda d: "not 1" in message.text)
        assert browser.execute_script("return window.explorer.good") == before["edits"]
        assert float(browser.find_element(By.ID, f"box-{entry}{names[big]}")
                     .get_attribute("value")) == pytest.approx(P[a, s, big] - 0.1)
        second = browser.find_element(By.ID, f"box-{entry}{names[other]}")
        second.clear()
        second.send_keys(f"{float(P[a, s, other]) + 0.1!r}\n")
        shown = settled(browser)
        assert set(shown["edits"]) == {entry + names[big], entry + names[other]}
        cli = solved_by_the_command_line(tmp_path, capsys, url, shown["edits"])
    assert shown["answer"]["value"] == pytest.approx(cli["value"], abs=1e-12)
    assert shown["answer"]["p_stop"] == pytest.approx(cli["p_stop"], abs=1e-12)


@pytest.mark.parametrize("seed", [5, 6])
def test_a_kinds_model_shows_the_kind_the_robot_offers_and_starts_with(browser, tmp_path,
                                                                     capsys, seed):
    """Where the robot chooses the next kind and the first, the map's offers column and the
    first kind equal the strategy that solve --exact writes for the page's model file."""
    from helpers import random_kinds_model_text
    from selenium.webdriver.common.by import By
    path = tmp_path / "kinds.toml"
    path.write_text(random_kinds_model_text(seed, 3, "robot", first="robot"))
    model = load_model(path)
    with serving(model) as url:
        opened(browser, url)
        strategy = settled(browser)["answer"]["strategy"]
        shown = {cell.get_attribute("data-state"): cell.text
                 for cell in browser.find_elements(By.CSS_SELECTOR, "#strategy td.offer")}
        note = browser.find_element(By.ID, "kinds").text
        edited = tmp_path / "edited.toml"
        edited.write_text(request(url + "/api/model-file", {"edits": {}})[1])
    written = tmp_path / "optimum.json"
    capsys.readouterr()
    assert main(["solve", "--exact", "--model", str(edited), "--policy-out", str(written),
                 "--quiet"]) == 0
    data = json.loads(written.read_text())
    assert shown == {state: by_m["1"] for state, by_m in data["offers"][0].items()}
    assert strategy["first"] == data["first"] and f"starts with a {data['first']}" in note


def jobs_running() -> int:
    """The explorer's job processes: the children of its fork server (a child of this
    process, where the test server runs)."""
    import psutil
    servers = [p for p in psutil.Process().children(recursive=True)
               if "forkserver" in " ".join(p.cmdline())]
    return sum(len(p.children()) for p in servers)


def test_a_page_that_goes_away_has_its_job_stopped(server):
    """A background request whose connection closes: its process is terminated."""
    from urllib.parse import urlparse
    where = urlparse(server)
    body = json.dumps({"edits": {"episode.max_rounds": 200}, "tab": "leaving"}).encode()
    head = (f"POST /api/rule HTTP/1.1\r\nHost: {where.hostname}\r\nContent-Type: "
            f"application/json\r\nContent-Length: {len(body)}\r\n\r\n").encode()
    for _ in range(600):              # the jobs of pages before this test have ended
        if not jobs_running():
            break
        time.sleep(0.1)
    with socket.create_connection((where.hostname, where.port)) as s:
        s.sendall(head + body)
        for _ in range(200):
            if jobs_running():
                break
            time.sleep(0.05)
        assert jobs_running() == 1
    for _ in range(100):
        if not jobs_running():
            break
        time.sleep(0.05)
    assert jobs_running() == 0
