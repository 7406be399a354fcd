// rtplan explore: the page keeps its own edit set (so every tab has its own model), sends
// the whole set with each request, and draws what the server solves exactly.
"use strict";

const BACKGROUND_DELAY_MS = 400;   // the rest after a change before the front and rule start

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
  tab: (crypto.randomUUID ? crypto.randomUUID() : String(Math.random()).slice(2)),
  running: {},        // kind -> the AbortController of its background request
  background: {},     // kind -> the last background answer drawn ({edits, data})
  backgroundTimer: null,
  draft: {},          // table entries typed into the row shown, not yet a distribution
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
  if (explorer.model.transitions) buildTables(box);
}

// A model without a family is edited in its transition tables: pick an action and a state,
// then type the row's entries; a row that does not sum to 1 keeps its typed entries (so that
// another can make it whole) and the last good model.
function buildTables(box) {
  const fs = document.createElement("fieldset");
  const options = names => names.map((n, i) => `<option value="${i}">${n}</option>`).join("");
  fs.innerHTML = `<legend>transitions (the model's tables)</legend>
    <div class="buttons"><label>action <select id="table-action">${options(explorer.model.actions)}</select></label>
    <label>state <select id="table-state">${options(explorer.model.states)}</select></label></div>
    <div id="table-row"></div>`;
  box.appendChild(fs);
  for (const id of ["table-action", "table-state"]) {
    $(id).addEventListener("change", () => { explorer.draft = {}; showRow(); });
  }
  showRow();
}

function entryName(a, s, n) {
  const m = explorer.model;
  return `transitions.${m.actions[a]}.${m.states[s]}.${m.states[n]}`;
}

function showRow() {
  if (!explorer.model.transitions) return;
  const a = Number($("table-action").value), s = Number($("table-state").value);
  const base = explorer.model.transitions[a][s];
  $("table-row").innerHTML = explorer.model.states.map((next, n) => {
    const name = entryName(a, s, n);
    const value = name in explorer.draft ? explorer.draft[name] :
      (name in explorer.good ? explorer.good[name] : base[n]);
    return `<div class="control"><label for="box-${name}">P(${next})</label>
      <input type="number" id="box-${name}" data-entry="${name}" min="0" max="1" step="0.01" value="${value}">
      <span></span><span class="message" id="message-${name}"></span></div>`;
  }).join("");
  for (const input of $("table-row").querySelectorAll("input[data-entry]")) {
    input.addEventListener("change", () => changeEntry(input.dataset.entry, input.value));
  }
}

function changeEntry(name, text) {
  const started = performance.now();
  const value = Number(text);
  if (text === "" || !Number.isFinite(value)) { showMessage(name, "not a number"); return; }
  explorer.draft = Object.assign({}, explorer.draft, {[name]: value});
  explorer.edits = Object.assign({}, explorer.good, explorer.draft);
  solve(started);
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
  explorer.draft = {};                              // the row is a distribution again
  if (JSON.stringify(sent) !== JSON.stringify(explorer.good)) {
    explorer.history.push(explorer.good);
  }
  explorer.good = sent;
  explorer.answer = reply.data;
  render(reply.data);
  showRow();
  // while a slider moves, the front and the rule would be cancelled as soon as started:
  // they are asked for once the page has rested a moment (older ones stop at once)
  for (const controller of Object.values(explorer.running)) if (controller) controller.abort();
  for (const kind of ["pareto", "rule"]) {
    $(kind).dataset.state = "updating";
    $(kind + "-status").textContent = "updating…";
  }
  clearTimeout(explorer.backgroundTimer);
  explorer.backgroundTimer = setTimeout(refreshBackground, BACKGROUND_DELAY_MS);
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

function colourOf(action) {
  const colours = explorer.model.colours;
  return colours[explorer.model.actions.indexOf(action) % colours.length];
}

// The Pareto front and the readable rule take seconds: after each solve they are asked for
// again, marked as updating until they arrive; a newer change aborts the older requests, and
// the server cancels their computations (the page's tab and the kind name them).
function refreshBackground() {
  const sent = explorer.good;
  for (const [kind, draw] of [["pareto", drawPareto], ["rule", drawRule]]) {
    if (explorer.running[kind]) explorer.running[kind].abort();
    const controller = new AbortController();
    explorer.running[kind] = controller;
    const panel = $(kind);
    panel.dataset.state = "updating";
    $(kind + "-status").textContent = "updating…";
    fetch("/api/" + kind, {method: "POST", headers: {"Content-Type": "application/json"},
                           body: JSON.stringify({edits: sent, tab: explorer.tab}),
                           signal: controller.signal})
      .then(async response => {
        const data = await response.json();
        if (explorer.running[kind] !== controller) return;       // a newer one is running
        explorer.running[kind] = null;
        if (!response.ok) {
          $(kind + "-status").textContent = data.error ? data.error.fault : "failed";
          panel.dataset.state = "failed";
          return;
        }
        explorer.background[kind] = {edits: sent, data: data};
        draw(data);
        panel.dataset.state = "done";
        $(kind + "-status").textContent = "";
      })
      .catch(() => {});                                          // aborted: a newer change
  }
}

function drawPareto(front) {
  const W = 420, H = 260, L = 52, B = 36, R = 12, T = 10;
  const points = front.vertices.map(v => [v.x, v.y]);
  const marks = Object.entries(front.markers).filter(([name]) => name !== "unconstrained optimum");
  // the axes span the front and the strategy shown; a marked strategy outside is named below
  const all = points.slice();
  const answer = explorer.answer;
  if (answer) all.push([answer.p_stop, answer.value]);
  const xs = all.map(p => p[0]), ys = all.map(p => p[1]);
  const pad = (lo, hi) => [lo - 0.05 * ((hi - lo) || 1), hi + 0.05 * ((hi - lo) || 1)];
  const [x0, x1] = pad(Math.min(...xs), Math.max(...xs));
  const [y0, y1] = pad(Math.min(...ys), Math.max(...ys));
  const inside = m => m.x >= x0 && m.x <= x1 && m.y >= y0 && m.y <= y1;
  const outside = marks.filter(([, m]) => !inside(m));
  const sx = x => L + (W - L - R) * (x - x0) / ((x1 - x0) || 1);
  const sy = y => H - B - (H - B - T) * (y - y0) / ((y1 - y0) || 1);
  const line = points.map(p => `${sx(p[0]).toFixed(1)},${sy(p[1]).toFixed(1)}`).join(" ");
  let svg = `<svg width="${W}" height="${H}" xmlns="http://www.w3.org/2000/svg">` +
    `<rect x="${L}" y="${T}" width="${W - L - R}" height="${H - B - T}" fill="white" stroke="#ccc"/>` +
    `<polyline points="${line}" fill="none" stroke="#4e79a7" stroke-width="2"/>`;
  for (const [name, m] of marks.filter(([, m]) => inside(m))) {
    svg += `<circle cx="${sx(m.x)}" cy="${sy(m.y)}" r="4" fill="#888"><title>${name}: P(stop) ${format(m.x, 4)}, value ${format(m.y, 6)}</title></circle>` +
      `<text x="${sx(m.x) + 6}" y="${sy(m.y) - 4}" font-size="10" fill="#555">${name}</text>`;
  }
  if (answer) {
    svg += `<circle id="pareto-current" cx="${sx(answer.p_stop)}" cy="${sy(answer.value)}" r="5" fill="#e15759"><title>the strategy shown: P(stop) ${format(answer.p_stop, 4)}, value ${format(answer.value, 6)}</title></circle>`;
  }
  svg += `<text x="${L}" y="${H - 20}" font-size="10">${format(x0, 3)}</text>` +
    `<text x="${W - R}" y="${H - 20}" font-size="10" text-anchor="end">${format(x1, 3)}</text>` +
    `<text x="${(L + W - R) / 2}" y="${H - 4}" font-size="11" text-anchor="middle">P(stop)</text>` +
    `<text x="${L - 4}" y="${sy(y0)}" font-size="10" text-anchor="end">${format(y0, 4)}</text>` +
    `<text x="${L - 4}" y="${sy(y1) + 8}" font-size="10" text-anchor="end">${format(y1, 4)}</text>` +
    `<text x="12" y="${(T + H - B) / 2}" font-size="11" text-anchor="middle" transform="rotate(-90 12 ${(T + H - B) / 2})">value</text></svg>`;
  $("pareto-plot").innerHTML = svg;
  $("pareto-note").textContent = `${front.vertices.length} vertices (${front.method}); red: the strategy shown.` +
    outside.map(([name, m]) => ` Off the axes: ${name} (P(stop) ${format(m.x, 4)}, value ${format(m.y, 6)}).`).join("");
}

function drawRule(rule) {
  $("rule-text").textContent = rule.text.join("\n");
  const lost = (100 * rule.share).toFixed(2);
  $("rule-note").textContent = (rule.within ?
    `The smallest rule within ${100 * rule.loss_allowed} % of the optimum: depth ${rule.depth}, value ${format(rule.value, 6)} (${lost} % of the range lost), P(stop) ${format(rule.p_stop, 4)}` :
    `No rule up to depth ${rule.depth} is within ${100 * rule.loss_allowed} %; the best of that depth: value ${format(rule.value, 6)} (${lost} % lost)`) +
    (rule.proven ? "; proven best of its depth." : `; the search stopped at its time limit (a rule of that depth may reach ${format(rule.bound, 6)}).`);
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
  const offers = answer.strategy.offers;
  const header = "<tr><th>state</th>" + [...Array(K).keys()].map(k => `<th>k = ${k}</th>`).join("") +
    (offers ? `<th>k = ${K}: offers</th>` : "") + "</tr>";
  const rows = explorer.model.states.map(state => {
    const cells = answer.strategy.first_round[state].map((a, k) => {
      const later = answer.strategy.changes[`${state}/${k}`];
      const title = later.length ? "changes: " + later.map(([t, b]) => `round ${t}: ${b}`).join(", ") : "the same in every round";
      const colour = colourOf(a);
      return `<td class="act" data-state="${state}" data-k="${k}" title="${title}" style="background:${colour}33">${a}${later.length ? " *" : ""}</td>`;
    });
    const offer = offers ? `<td class="offer" data-state="${state}">${offers[state]}</td>` : "";
    return `<tr><th>${state}</th>${cells.join("")}${offer}</tr>`;
  });
  table.innerHTML = header + rows.join("");
  $("kinds").textContent = (answer.strategy.first ? `The robot starts with a ${answer.strategy.first} trigger. ` : "") +
    (offers ? `At the choice (k = ${K}) it offers the kind in the last column, with the ${explorer.model.forced_action}.` : "");
  $("legend").innerHTML = actions.map(a => `<span class="swatch" style="background:${colourOf(a)}"></span>${a}`).join("");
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
  explorer.draft = {};
  showRow();
}

// The downloads: the page's model (its last good edit set) as the server writes it.
const DOWNLOADS = {"download-model": ["/api/model-file", "-edited.toml", "application/toml"],
                   "download-strategy": ["/api/strategy-file", "-strategy.json", "application/json"],
                   "download-drn": ["/api/drn", "-episodic.drn", "text/plain"],
                   "download-map": ["/api/map-png", "-strategy.png", "image/png"]};

async function download(id) {
  const [path, suffix, type] = DOWNLOADS[id];
  const reply = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json"},
                                   body: JSON.stringify({edits: explorer.good})});
  const blob = new Blob([await reply.arrayBuffer()], {type: type});
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = explorer.model.model + suffix;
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
  for (const id of Object.keys(DOWNLOADS)) $(id).addEventListener("click", () => download(id));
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
