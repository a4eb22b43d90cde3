// shapefam web page: sketch -> live ranked 3D suggestions -> refine with sliders -> download.
import { SketchPad } from './sketch.js';
import { Viewer } from './viewer.js';

const K = 3;                 // suggestions shown
const SUGGEST_DEBOUNCE = 250; // ms after the last change of the drawing
const FIT_DRAWINGS = 30;      // drawings per suggestion for "Fit to my drawing" (the server's limit)
const NETWORK_HINT = "ranked by the network's probability · click one to refine it";
const FIT_HINT = 'fitted to your drawing · ranked by how closely each one matches it';
const FIT_TITLE = 'Draw each suggestion, adjust its parameters until the drawing matches yours, '
  + 'and rank them by how closely they match (several seconds)';
const REFINE_STEPS = 2;        // steps of the learned refiner for "Match my lines"
const REFINE_HINT = "corrected by the refiner to match your lines · ranked by the network's probability";
const BUILD_DEBOUNCE = 180;   // ms after the last slider move

const $ = (sel) => document.querySelector(sel);
const state = {
  rulesets: [], ruleset: null, detail: null,
  suggestions: [], selected: 0,
  params: null, baseParams: null, meshId: null,
  seq: 0, inFlight: false, pending: false, buildSeq: 0,
  suggestCount: 0, buildCount: 0,
};

const sketch = new SketchPad($('#sketch'));
const mainViewer = new Viewer($('#viewer-main'));
const cardViewers = [];

// ------------------------------------------------------------------ helpers
function setStatus(text, kind = '') {
  const el = $('#status');
  el.textContent = text;
  el.className = `status ${kind}`;
}

async function api(path, options = {}) {
  const res = await fetch(path, options);
  const type = res.headers.get('content-type') || '';
  const body = type.includes('application/json') ? await res.json() : await res.blob();
  if (!res.ok) {
    const msg = body && body.error ? body.error + (body.field ? ` (${body.field})` : '') : `HTTP ${res.status}`;
    throw new Error(msg);
  }
  return body;
}

function debounce(fn, ms) {
  let t = null;
  const wrapped = (...args) => { clearTimeout(t); t = setTimeout(() => fn(...args), ms); };
  wrapped.cancel = () => clearTimeout(t);
  return wrapped;
}

const pretty = (s) => String(s).replace(/[_-]+/g, ' ');

function formatValue(p, v) {
  if (p.unit === 'count') return String(Math.round(v));
  const span = p.high - p.low;
  const digits = span >= 100 ? 0 : span >= 10 ? 1 : span >= 1 ? 2 : 3;
  const unit = p.unit === 'deg' ? '°' : p.unit ? ` ${p.unit}` : '';
  return `${v.toFixed(digits)}${unit}`;
}

// Which continuous parameters apply for the chosen discrete values (ParameterSpace.mask).
function applicable(space, params) {
  const gated = new Set(space.applies.flatMap((r) => r.enables));
  const on = new Set();
  for (const r of space.applies) {
    if (Object.entries(r.when).every(([k, v]) => params[k] === v)) r.enables.forEach((n) => on.add(n));
  }
  return space.continuous.filter((p) => !gated.has(p.name) || on.has(p.name)).map((p) => p.name);
}

// ------------------------------------------------------------------ rule sets
async function loadRulesets() {
  state.rulesets = await api('/api/rulesets');
  const sel = $('#ruleset');
  sel.innerHTML = '';
  for (const r of state.rulesets) {
    const opt = document.createElement('option');
    opt.value = r.name;
    opt.textContent = pretty(r.name) + (r.has_model ? '' : ' (no sketch model)');
    sel.appendChild(opt);
  }
  const first = state.rulesets.find((r) => r.has_model) || state.rulesets[0];
  sel.value = first.name;
  sel.addEventListener('change', () => selectRuleset(sel.value));
  await selectRuleset(first.name);
}

async function selectRuleset(name) {
  state.ruleset = name;
  state.detail = await api(`/api/rulesets/${encodeURIComponent(name)}`);
  const [az, el] = state.detail.dimension === 2 ? [0, 0] : [30, 18];
  mainViewer.setView(az, el);
  cardViewers.forEach((v) => v.setView(az, el));
  state.suggestions = [];
  state.selected = 0;
  mainViewer.clear();
  renderCards();
  if (!state.detail.has_model) {
    setStatus(`No sketch model for ${pretty(name)}: explore it with the sliders`, '');
    setParams(state.detail.default, { base: true });
    rebuild();
    return;
  }
  state.params = null;
  renderRefine();
  updateDownloads(null);
  if (!sketch.isEmpty) suggestNow();
  else setStatus('Draw a shape to get suggestions');
}

// ------------------------------------------------------------------ suggestions
const scheduleSuggest = debounce(() => suggestNow(), SUGGEST_DEBOUNCE);

async function suggestRequest(fit = 0, refine = 0) {
  const strokes = sketch.allStrokes();
  const widths = new Set(strokes.map((s) => s.width));
  if (sketch.background || widths.size > 1) {   // one image carries mixed widths and uploads
    const form = new FormData();
    form.append('ruleset', state.ruleset);
    form.append('k', String(K));
    if (fit) form.append('fit', String(fit));
    if (refine) form.append('refine', String(refine));
    form.append('image', await sketch.toPNG(), 'sketch.png');
    return { method: 'POST', body: form };
  }
  const body = {
    ruleset: state.ruleset, k: K, canvas: sketch.size,
    stroke_width: strokes[0].width, strokes: strokes.map((s) => s.points),
  };
  if (fit) body.fit = fit;
  if (refine) body.refine = refine;
  return { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) };
}

async function suggestNow() {
  scheduleSuggest.cancel();
  if (!state.detail || !state.detail.has_model) return;
  if (sketch.isEmpty) {
    state.suggestions = [];
    renderCards();
    setStatus('Draw a shape to get suggestions');
    return;
  }
  if (state.inFlight) { state.pending = true; return; }  // latest drawing goes next
  state.inFlight = true;
  const seq = ++state.seq;
  const ruleset = state.ruleset;
  setStatus('Thinking…', 'busy');
  try {
    const res = await api('/api/suggest', await suggestRequest());
    if (seq === state.seq && ruleset === state.ruleset) {
      state.suggestCount++;
      $('#cards-hint').textContent = NETWORK_HINT;
      applySuggestions(res.suggestions);
      const note = state.detail.untrained ? ' · untrained model' : '';
      setStatus(`${res.suggestions.length} suggestions · ${Math.round(res.elapsed_ms)} ms${note}`, 'ok');
    }
  } catch (err) {
    setStatus(err.message, 'error');
  } finally {
    state.inFlight = false;
    if (state.pending) { state.pending = false; suggestNow(); }
  }
}

// A slower second look at the same sketch (fit or refine): one request, its own button, status
// and hint; a newer drawing or another rule set drops its answer
async function correctNow({ button, request, busy, done, hint }) {
  if (!state.detail || !state.detail.has_model || sketch.isEmpty || state.inFlight) return;
  scheduleSuggest.cancel();
  state.inFlight = true;
  const seq = ++state.seq;
  const ruleset = state.ruleset;
  $(button).disabled = true;
  setStatus(busy, 'busy');
  try {
    const res = await api('/api/suggest', await request());
    if (seq === state.seq && ruleset === state.ruleset) {
      $('#cards-hint').textContent = hint;
      applySuggestions(res.suggestions);
      setStatus(`${res.suggestions.length} suggestions ${done} · ${(res.elapsed_ms / 1000).toFixed(1)} s`, 'ok');
    }
  } catch (err) {
    setStatus(err.message, 'error');
  } finally {
    state.inFlight = false;
    renderCards();
    if (state.pending) { state.pending = false; suggestNow(); }
  }
}

// "Fit to my drawing": the same suggestions, each fitted to the sketch and re-ranked (slow)
function fitNow() {
  if (!state.detail || state.detail.fit_recommended === false) return;
  return correctNow({ button: '#fit', request: () => suggestRequest(FIT_DRAWINGS), hint: FIT_HINT,
                      busy: 'Fitting the suggestions to your drawing… (several seconds)',
                      done: 'fitted to your drawing' });
}

// "Match my lines": the same suggestions, their proportions corrected by the learned refiner
function refineNow() {
  if (!state.detail || !state.detail.has_refiner) return;
  return correctNow({ button: '#refine-lines', request: () => suggestRequest(0, REFINE_STEPS),
                      hint: REFINE_HINT, busy: 'Matching the suggestions to your lines…',
                      done: 'matched to your lines' });
}

function applySuggestions(list) {
  state.suggestions = list;
  state.selected = Math.min(state.selected, Math.max(0, list.length - 1));
  renderCards();
  list.forEach((s, i) => cardViewers[i].load(s.mesh_url).catch((e) => console.warn(e)));
  if (list.length) select(state.selected);
}

function renderCards() {
  const wrap = $('#cards');
  const list = state.suggestions;
  while (cardViewers.length < K) {
    const card = document.createElement('div');
    card.className = 'card';
    card.innerHTML = `<div class="viewer"></div>
      <div class="card-info"><div class="card-title"><span class="rank"></span><span class="label"></span></div>
      <span class="prob"></span></div><div class="prob-bar"><span></span></div>`;
    const i = cardViewers.length;
    card.addEventListener('click', () => select(i));
    const v = new Viewer(card.querySelector('.viewer'), { zoom: false });  // wheel scrolls the page
    v.card = card;
    cardViewers.push(v);
  }
  let empty = wrap.querySelector('.cards-empty');
  if (!empty) {
    empty = document.createElement('div');
    empty.className = 'cards-empty';
    wrap.appendChild(empty);
  }
  empty.textContent = state.detail && !state.detail.has_model
    ? 'This shape family has no sketch model yet.'
    : 'Suggestions appear here as you draw.';
  empty.style.display = list.length ? 'none' : '';
  const fitOk = !state.detail || state.detail.fit_recommended !== false;
  $('#fit').disabled = !list.length || !fitOk;
  const refineOk = !!(state.detail && state.detail.has_refiner);
  $('#refine-lines').hidden = !refineOk;
  $('#refine-lines').disabled = !list.length || !refineOk;
  $('#fit').title = fitOk ? FIT_TITLE
    : 'Fitting measured no better than the network for this shape family';
  cardViewers.forEach((v, i) => {
    const s = list[i];
    if (!v.card.parentNode) wrap.insertBefore(v.card, empty);
    v.card.style.display = s ? '' : 'none';
    v.card.classList.toggle('selected', !!s && i === state.selected);
    v.card.dataset.rank = s ? s.rank : '';
    if (!s) { v.clear(); return; }
    v.card.querySelector('.rank').textContent = s.rank;
    v.card.querySelector('.label').textContent = Object.values(s.discrete).map(pretty).join(' · ') || pretty(state.ruleset);
    v.card.querySelector('.prob').textContent = `${(s.probability * 100).toFixed(1)}%`;
    v.card.querySelector('.prob-bar > span').style.width = `${Math.max(2, s.probability * 100)}%`;
  });
}

function select(i) {
  const s = state.suggestions[i];
  if (!s) return;
  state.selected = i;
  cardViewers.forEach((v, j) => v.card.classList.toggle('selected', j === i));
  setParams(s.params, { base: true });
  state.meshId = s.mesh_id;
  updateDownloads(s.mesh_id);
  updateTitle();
  $('#selected-meta').textContent = Object.values(s.discrete).map(pretty).join(' · ');
  mainViewer.load(s.mesh_url).catch((e) => setStatus(`could not load the mesh: ${e.message}`, 'error'));
}

// ------------------------------------------------------------------ refine
function isRefined() {
  if (!state.params || !state.baseParams) return false;
  return Object.keys(state.params).some((k) => state.params[k] !== state.baseParams[k]);
}

function updateTitle() {
  const s = state.suggestions[state.selected];
  const name = s ? `Suggestion ${s.rank}` : state.detail ? pretty(state.ruleset) : 'Selected shape';
  $('#selected-title').textContent = isRefined() ? `${name} · refined` : name;
}

function setParams(params, { base = false } = {}) {
  state.params = { ...params };
  if (base) state.baseParams = { ...params };
  renderRefine();
  updateTitle();
}

function renderRefine() {
  const disc = $('#discrete-controls');
  const sliders = $('#sliders');
  disc.innerHTML = '';
  sliders.innerHTML = '';
  $('#reset-params').disabled = !state.params || !state.baseParams;
  if (!state.params || !state.detail) {
    sliders.innerHTML = '<p class="hint">Parameters of the selected suggestion appear here.</p>';
    return;
  }
  const space = state.detail.space;
  for (const p of space.discrete) {
    const label = document.createElement('label');
    label.innerHTML = `<span>${pretty(p.name)}</span>`;
    const sel = document.createElement('select');
    sel.dataset.param = p.name;
    for (const v of p.values) {
      const o = document.createElement('option');
      o.value = v; o.textContent = pretty(v);
      sel.appendChild(o);
    }
    sel.value = state.params[p.name];
    sel.addEventListener('change', () => {
      state.params[p.name] = sel.value;
      renderRefine();
      updateTitle();
      scheduleBuild();
    });
    label.appendChild(sel);
    disc.appendChild(label);
  }
  const on = new Set(applicable(space, state.params));
  for (const p of space.continuous) {
    if (!on.has(p.name)) continue;
    const row = document.createElement('div');
    row.className = 'slider';
    // a parameter the sketch view cannot show (e.g. a pendant's thickness) is the user's to set
    const hidden = p.visible === false;
    row.title = (p.description || p.name) + (hidden ? ' (a drawing cannot show this: set it here)' : '');
    const step = p.unit === 'count' ? 1 : (p.high - p.low) / 500;
    row.innerHTML = `<div class="slider-head"><span class="slider-name">${pretty(p.name)}</span>
      ${hidden ? '<span class="slider-tag">not in the sketch</span>' : ''}
      <span class="slider-value"></span></div>
      <input type="range" min="${p.low}" max="${p.high}" step="${step}" data-param="${p.name}">`;
    const input = row.querySelector('input');
    const out = row.querySelector('.slider-value');
    input.value = state.params[p.name];
    const show = () => {
      out.textContent = formatValue(p, Number(input.value));
      const base = state.baseParams && state.baseParams[p.name];
      row.classList.toggle('changed', base !== undefined && Math.abs(Number(input.value) - base) > step / 2);
    };
    show();
    input.addEventListener('input', () => {
      state.params[p.name] = Number(input.value);
      show();
      updateTitle();
      scheduleBuild();
    });
    sliders.appendChild(row);
  }
}

const scheduleBuild = debounce(() => rebuild(), BUILD_DEBOUNCE);

async function rebuild() {
  if (!state.params) return;
  const seq = ++state.buildSeq;
  try {
    const res = await api('/api/build', {
      method: 'POST', headers: { 'Content-Type': 'application/json' },
      body: JSON.stringify({ ruleset: state.ruleset, params: state.params, seed: 0, format: 'glb', response: 'json' }),
    });
    if (seq !== state.buildSeq) return;
    state.meshId = res.mesh_id;
    updateDownloads(res.mesh_id);
    await mainViewer.load(res.mesh_url, { keepView: true });
    if (seq === state.buildSeq) state.buildCount++;
  } catch (err) {
    setStatus(err.message, 'error');
  }
}

function updateDownloads(meshId) {
  for (const fmt of ['glb', 'obj', 'stl']) {
    const a = $(`#download-${fmt}`);
    if (meshId) {
      a.href = `/api/meshes/${meshId}.${fmt}?download=1`;
      a.setAttribute('download', `${state.ruleset}-${meshId}.${fmt}`);
      a.classList.remove('disabled');
    } else {
      a.removeAttribute('href');
      a.classList.add('disabled');
    }
  }
}

// ------------------------------------------------------------------ sketch tools
function updateTools() {
  $('#undo').disabled = !sketch.canUndo();
  $('#redo').disabled = !sketch.canRedo();
  $('#clear').disabled = sketch.isEmpty;
  $('#sketch-empty').classList.toggle('hidden', !sketch.isEmpty);
}

sketch.addEventListener('drawing', () => {
  $('#sketch-empty').classList.add('hidden');
  if ($('#live').checked) scheduleSuggest();
});
sketch.addEventListener('change', () => {
  updateTools();
  if ($('#live').checked || sketch.isEmpty) scheduleSuggest();
});
$('#live').addEventListener('change', () => { if ($('#live').checked) scheduleSuggest(); });
$('#fit').addEventListener('click', () => fitNow());
$('#refine-lines').addEventListener('click', () => refineNow());
$('#undo').addEventListener('click', () => sketch.undo());
$('#redo').addEventListener('click', () => sketch.redo());
$('#clear').addEventListener('click', () => sketch.clear());
$('#reset-params').addEventListener('click', () => {
  if (!state.baseParams) return;
  setParams(state.baseParams);
  scheduleBuild();
});
const widthInput = $('#stroke-width');
widthInput.addEventListener('input', () => {
  sketch.width = Number(widthInput.value);
  $('#stroke-width-value').textContent = `${widthInput.value} px`;
});
$('#upload').addEventListener('change', async (ev) => {
  const file = ev.target.files[0];
  ev.target.value = '';
  if (!file) return;
  try {
    sketch.setBackground(await createImageBitmap(file));
  } catch (err) {
    setStatus(`could not read ${file.name}: not an image`, 'error');
  }
});
window.addEventListener('keydown', (ev) => {
  if (!(ev.ctrlKey || ev.metaKey) || ev.target.tagName === 'INPUT' && ev.target.type !== 'range') return;
  const key = ev.key.toLowerCase();
  if (key === 'z' && !ev.shiftKey) { ev.preventDefault(); sketch.undo(); }
  else if ((key === 'z' && ev.shiftKey) || key === 'y') { ev.preventDefault(); sketch.redo(); }
});

// Tests and the console can look at the page's state.
window.shapefam = { state, sketch, mainViewer, cardViewers, suggestNow };

updateTools();
renderCards();
loadRulesets().catch((err) => setStatus(`could not load rule sets: ${err.message}`, 'error'));
