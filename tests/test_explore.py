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
from rtplan.model import load_model


@pytest.fixture(scope="module")
def server():
    """The explorer over the bundled model, on a free port, in a thread of this process."""
    import uvicorn

    from rtplan.explore.server import app
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    config = uvicorn.Config(app(load_model()), host="127.0.0.1", port=port, log_level="error")
    running = uvicorn.Server(config)
    thread = threading.Thread(target=running.run, daemon=True)
    thread.start()
    for _ in range(200):
        if running.started:
            break
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}"
    running.should_exit = True
    thread.join(10)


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


def request(url: str, body=None, raw: bytes | None = None) -> tuple[int, object]:
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(url, data=data, method="POST" if data is not None else "GET",
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=60) as reply:
            text = reply.read().decode()
            status = reply.status
    except urllib.error.HTTPError as exc:
        text, status = exc.read().decode(), exc.code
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
@given(path=st.sampled_from(["/api/solve", "/api/session", "/api/model-file"]), body=bodies)
def test_the_api_answers_bad_requests_with_a_4xx_naming_the_field(server, path, body):
    status, answer = request(server + path, raw=json.dumps(body).encode())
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
