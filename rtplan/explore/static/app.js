// rtplan explore: the page keeps its own edit set (so every tab has its own model), sends
// the whole set with each request, and draws what the server solves exactly.
"use strict";

const COLOURS = ["#4e79a7", "#f28e2b", "#59a14f", "#e15759", "#b07aa1", "#76b7b2", "#edc948",
                 "#9c755f", "#bab0ac", "#ff9da7"];

const explorer = {
  model: null,        // GET /api/model
  edits: {},          // parameter -> number: the model on the page
  good: {},           // the last edit set the server solved
  history: [],        // earlier good edit sets, for undo
  latest: 0,          // the newest solve request; older answers are dropped
  answer: null,       // the last solve answer
  session: null,      // the last simulated session
  at: 0,              // the player's step
  playing: null,
  timings: [],        // ms from a control's change to the first frame after the redraw
};
window.explorer = explorer;

function $(id) { return document.getElementById(id); }

async function post(path, body) {
  const response = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json"},
                                      body: JSON.stringify(body)});
  const text = await response.text();
  let data = null;
  try { data = JSON.parse(text); } catch (e) { data = text; }
  return {ok: response.ok, data: data};
}

function format(x, digits) { return (x === null || x === undefined) ? "–" : Number(x).toPrecision(digits); }

function buildControls() {
  const box = $("controls");
  const groups = {};
  for (const c of explorer.model.controls) {
    if (!groups[c.group]) {
      const fs = document.createElement("fieldset");
      const legend = document.createElement("legend");
      legend.textContent = c.group;
      fs.appendChild(legend);
      box.appendChild(fs);
      groups[c.group] = fs;
    }
    const row = document.createElement("div");
    row.className = "control";
    row.innerHTML = `<label for="range-${c.name}">${c.label}</label>
      <input type="range" id="range-${c.name}" min="${c.low}" max="${c.high}" step="${c.step}" value="${c.value}">
      <input type="number" id="box-${c.name}" min="${c.low}" max="${c.high}" step="${c.step}" value="${c.value}">
      <span class="message" id="message-${c.name}"></span>`;
    groups[c.group].appendChild(row);
    const range = row.querySelector("input[type=range]");
    const number = row.querySelector("input[type=number]");
    range.addEventListener("input", () => { number.value = range.value; change(c, range.value); });
    number.addEventListener("change", () => { range.value = number.value; change(c, number.value); });
  }
}

function change(control, text) {
  const started = performance.now();
  const value = Number(text);
  const next = Object.assign({}, explorer.edits);
  if (text === "" || !Number.isFinite(value)) {
    showMessage(control.name, "not a number");
    return;
  }
  if (value === control.value) delete next[control.name]; else next[control.name] = value;
  explorer.edits = next;
  solve(started);
}

function showMessage(name, text) {
  const span = $("message-" + name);
  const box = $("box-" + name) || $(name);
  if (span) span.textContent = text;
  if (box) box.classList.toggle("invalid", Boolean(text));
}

function clearMessages() {
  for (const span of document.querySelectorAll(".message")) span.textContent = "";
  for (const box of document.querySelectorAll("input.invalid")) box.classList.remove("invalid");
}

function constraint() {
  return $("constraint-on").checked ? Number($("constraint").value) : null;
}

async function solve(started) {
  const id = ++explorer.latest;
  $("status").textContent = "solving…";
  const sent = explorer.edits;
  const reply = await post("/api/solve", {edits: sent, constraint: constraint()});
  if (id !== explorer.latest) return;               // a newer change is on its way
  if (!reply.ok) {
    const error = reply.data && reply.data.error ? reply.data.error : {field: "body", fault: String(reply.data)};
    const name = error.field.startsWith("edits.") ? error.field.slice(6) : error.field;
    clearMessages();
    showMessage($("message-" + name) ? name : lastChanged(sent), error.fault);
    explorer.edits = explorer.good;                 // the last good model stays
    $("status").textContent = "kept the last good model";
    return;
  }
  clearMessages();
  if (JSON.stringify(sent) !== JSON.stringify(explorer.good)) {
    explorer.history.push(explorer.good);
  }
  explorer.good = sent;
  explorer.answer = reply.data;
  render(reply.data);
  $("undo").disabled = explorer.history.length === 0;
  requestAnimationFrame(() => {
    if (started !== undefined) explorer.timings.push(performance.now() - started);
    $("status").textContent = `solved exactly in ${(1000 * reply.data.seconds).toFixed(1)} ms`;
  });
}

function lastChanged(edits) {
  const names = Object.keys(edits);
  return names.length ? names[names.length - 1] : "constraint";
}

function render(answer) {
  $("value").textContent = format(answer.value, 6);
  $("p_stop").textContent = format(answer.p_stop, 4);
  $("expected_rounds").textContent = format(answer.expected_rounds, 4);
  const good = Object.keys(answer).find(k => k.startsWith("expected_") && k !== "expected_rounds");
  $("good-label").textContent = good.replace("expected_", "expected ");
  $("expected_good").textContent = format(answer[good], 4);
  const mixture = answer.mixture;
  $("mixture").textContent = mixture ? `The constrained optimum mixes two strategies (weights ` +
    `${mixture.weights.map(w => w.toFixed(3)).join(", ")}, drawn once per session); the map shows the first.` : "";
  const actions = explorer.model.actions;
  const K = explorer.model.choice_after;
  const table = $("strategy");
  const header = "<tr><th>state</th>" + [...Array(K).keys()].map(k => `<th>k = ${k}</th>`).join("") + "</tr>";
  const rows = explorer.model.states.map(state => {
    const cells = answer.strategy.first_round[state].map((a, k) => {
      const later = answer.strategy.changes[`${state}/${k}`];
      const title = later.length ? "changes: " + later.map(([t, b]) => `round ${t}: ${b}`).join(", ") : "the same in every round";
      const colour = COLOURS[actions.indexOf(a) % COLOURS.length];
      return `<td class="act" data-state="${state}" data-k="${k}" title="${title}" style="background:${colour}33">${a}${later.length ? " *" : ""}</td>`;
    });
    return `<tr><th>${state}</th>${cells.join("")}</tr>`;
  });
  table.innerHTML = header + rows.join("");
  $("legend").innerHTML = actions.map((a, i) => `<span class="swatch" style="background:${COLOURS[i % COLOURS.length]}"></span>${a}`).join("");
}

async function simulate() {
  const seed = Number($("seed").value);
  const reply = await post("/api/session", {edits: explorer.good, seed: seed});
  if (!reply.ok) { showMessage("seed", reply.data.error.fault); return; }
  showMessage("seed", "");
  explorer.session = reply.data;
  explorer.at = 0;
  const rows = reply.data.steps.map((s, i) => `<tr data-step="${i}"><td>${s.step + 1}</td><td>${s.trigger}</td>` +
    `<td>${s.state}</td><td>${s.k}</td><td>${s.action}</td><td>${s.outcome || ""}</td>` +
    `<td>${s.next_state || "(over)"}</td><td>${s.reward}</td></tr>`);
  $("session").innerHTML = "<tr><th>round</th><th>trigger</th><th>state</th><th>k</th><th>action</th>" +
    "<th>choice</th><th>next state</th><th>reward</th></tr>" + rows.join("");
  highlight();
}

function highlight() {
  for (const row of document.querySelectorAll("#session tr[data-step]")) {
    row.classList.toggle("current", Number(row.dataset.step) === explorer.at);
  }
}

function step() {
  if (!explorer.session) return;
  explorer.at = Math.min(explorer.at + 1, explorer.session.steps.length - 1);
  highlight();
}

function play() {
  if (explorer.playing) { clearInterval(explorer.playing); explorer.playing = null; $("play").textContent = "play"; return; }
  $("play").textContent = "pause";
  explorer.playing = setInterval(() => {
    if (!explorer.session || explorer.at >= explorer.session.steps.length - 1) { play(); return; }
    step();
  }, 400);
}

function setControls(edits) {
  for (const c of explorer.model.controls) {
    const v = c.name in edits ? edits[c.name] : c.value;
    $("range-" + c.name).value = v;
    $("box-" + c.name).value = v;
  }
}

async function download() {
  const reply = await fetch("/api/model-file", {method: "POST", headers: {"Content-Type": "application/json"},
                                                body: JSON.stringify({edits: explorer.good})});
  const blob = new Blob([await reply.text()], {type: "application/toml"});
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = `${explorer.model.model}-edited.toml`;
  link.click();
}

async function start() {
  explorer.model = await (await fetch("/api/model")).json();
  $("model-name").textContent = `— ${explorer.model.model}`;
  buildControls();
  $("undo").addEventListener("click", () => {
    if (!explorer.history.length) return;
    const previous = explorer.history.pop();
    explorer.edits = previous; explorer.good = previous;
    setControls(previous); clearMessages(); solve();
  });
  $("reset").addEventListener("click", () => { explorer.edits = {}; setControls({}); clearMessages(); solve(); });
  $("download-model").addEventListener("click", download);
  $("constraint-on").addEventListener("change", () => {
    $("constraint").disabled = $("constraint-range").disabled = !$("constraint-on").checked; solve(performance.now());
  });
  $("constraint-range").addEventListener("input", () => { $("constraint").value = $("constraint-range").value; solve(performance.now()); });
  $("constraint").addEventListener("change", () => { $("constraint-range").value = $("constraint").value; solve(performance.now()); });
  $("new-session").addEventListener("click", simulate);
  $("step").addEventListener("click", step);
  $("play").addEventListener("click", play);
  await solve();
  document.body.dataset.ready = "yes";
}

start();
