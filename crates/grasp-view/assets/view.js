// grasp view: the page's script. It reads the data element and draws the timeline
// (canvas lanes, SVG marks), the objects at a frame, the Phase II calls and the links
// between actions and schemas. No network, no library.
(function () {
  'use strict';
  const started = performance.now();
  const D = JSON.parse(document.getElementById('grasp-data').textContent);
  const T = D.timeline || null;
  const $ = (id) => document.getElementById(id);
  const SVG = 'http://www.w3.org/2000/svg';
  const PALETTE = ['#2f6fdf', '#e07b1a', '#3c9a5f', '#c2185b', '#7b3fb8', '#0f7d6b', '#b8860b', '#5d6d7e', '#d9534f', '#17a2b8', '#8e5a2b', '#6c8ebf'];
  const LAYER_MARK = ['#1d232b', '#2f6fdf', '#3c9a5f', '#7b3fb8'];
  const LANE_H = 12, LABEL_W = 240, TOP = 44, MAX_LANES = 1500;

  function svg(tag, attrs, parent) {
    const e = document.createElementNS(SVG, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  }
  function html(tag, text, cls, parent) {
    const e = document.createElement(tag);
    if (text !== undefined && text !== null) e.textContent = text;
    if (cls) e.className = cls;
    if (parent) parent.appendChild(e);
    return e;
  }
  const nodes = new Map();
  if (T) for (const n of T.nodes) nodes.set(n[0], { name: n[1], cls: n[2], agent: n[3] });
  const nodeName = (id) => (nodes.get(id) || { name: 'node_' + id }).name;
  const predName = (p) => (T && T.preds[p]) || ('p' + p);
  const colour = (p) => PALETTE[p % PALETTE.length];

  // ---- summary
  {
    const p2 = D.phase2;
    let s = `domain ${D.domain}: frames ${D.first}\u2013${D.last}, ${D.actions.length} actions, ${D.schemas.length} schemas, ${D.objects.length} objects`;
    if (D.demonstrations > 1) s += `, ${D.demonstrations} demonstrations`;
    if (p2) {
      const done = p2.actions.filter((a) => a.outcome === 'done').length;
      s += `; Phase II: ${done} of ${p2.actions.length} actions done`;
      if (p2.task_success === true) s += ', task succeeded';
      if (p2.task_success === false) s += ', task failed';
    }
    if (!T) s += ' (no timeline.jsonl: run grasp learn with --timeline for the scene graph lanes and the objects)';
    $('summary').textContent = s;
  }

  // ---- lanes
  const allLanes = T ? T.lanes.map((l) => {
    const preds = new Set();
    for (let i = 2; i < l[3].length; i += 4) preds.add(l[3][i]);
    const label = `${nodeName(l[0])} \u2192 ${nodeName(l[1])}`;
    const text = (label + ' ' + D.layers[l[2]] + ' ' + [...preds].map(predName).join(' ')).toLowerCase();
    return { s: l[0], o: l[1], layer: l[2], seg: l[3], label, text };
  }) : [];
  let lanes = allLanes.slice(0, MAX_LANES);

  // ---- the view over frames
  const first = D.first, last = D.last + 1;
  let v0 = first, v1 = Math.max(last, first + 1);
  let selected = -1, scrubFrame = first;
  const box = $('timeline');
  const canvas = html('canvas', null, null, box);
  const overlay = svg('svg', { class: 'overlay' }, box);
  const ctx = canvas.getContext('2d');
  let plotW = 100;
  const fx = (f) => LABEL_W + (f - v0) / (v1 - v0) * plotW;
  const xf = (x) => v0 + (x - LABEL_W) / plotW * (v1 - v0);

  // Action marks: built once, moved on every redraw.
  const shadeP = svg('rect', { class: 'shade-p', visibility: 'hidden' }, overlay);
  const shadeE = svg('rect', { class: 'shade-e', visibility: 'hidden' }, overlay);
  const cursor = svg('line', { class: 'cursor' }, overlay);
  const marks = D.actions.map((a, i) => {
    const g = svg('g', { class: 'action', 'data-index': i }, overlay);
    const pw = svg('rect', { class: 'pwin', y: 20, height: 8 }, g);
    const ew = svg('rect', { class: 'ewin', y: 20, height: 8 }, g);
    const ep = svg('rect', { class: 'episode', y: 29, height: 7, 'data-index': i }, g);
    const mk = svg('rect', { class: 'action-mark', y: 17, height: 22, width: 6, 'data-index': i, 'data-schema': a.schema }, g);
    // Each mark says which action it is: its number, as in the details and Phase II.
    const lb = svg('text', { class: 'action-label', y: 15 }, g);
    lb.textContent = String(a.index + 1);
    for (const e of [ep, mk]) {
      e.addEventListener('click', (ev) => { ev.stopPropagation(); select(i); });
      e.addEventListener('mousemove', (ev) => tip(ev, actionTip(a)));
      e.addEventListener('mouseleave', untip);
    }
    return { a, pw, ew, ep, mk, lb };
  });

  function niceStep(span, px) {
    const raw = span / Math.max(1, px / 90);
    const p = Math.pow(10, Math.floor(Math.log10(Math.max(raw, 1))));
    for (const m of [1, 2, 5, 10]) if (m * p >= raw) return m * p;
    return 10 * p;
  }

  function draw() {
    const w = Math.max(400, box.clientWidth);
    plotW = w - LABEL_W - 8;
    const h = TOP + lanes.length * LANE_H + 6;
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
    canvas.style.width = w + 'px'; canvas.style.height = h + 'px';
    overlay.setAttribute('width', w); overlay.setAttribute('height', h);
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, w, h);
    ctx.font = '11px system-ui, sans-serif';
    ctx.textBaseline = 'middle';
    // axis
    const step = niceStep(v1 - v0, plotW);
    ctx.fillStyle = '#6b7480'; ctx.strokeStyle = '#e6e9ec';
    for (let f = Math.ceil(v0 / step) * step; f < v1; f += step) {
      const x = fx(f);
      ctx.beginPath(); ctx.moveTo(x + 0.5, 12); ctx.lineTo(x + 0.5, h); ctx.stroke();
      ctx.fillText(String(f), x + 2, 7);
    }
    ctx.fillStyle = '#1d232b';
    ctx.fillText('actions (P window, episode, E window)', 4, 28);
    // lanes
    let prevLayer = -1;
    for (let i = 0; i < lanes.length; i++) {
      const l = lanes[i], y = TOP + i * LANE_H;
      if (l.layer !== prevLayer) {
        ctx.fillStyle = '#d9dde2'; ctx.fillRect(0, y - 1, w, 1);
        prevLayer = l.layer;
      }
      ctx.globalAlpha = 1;
      ctx.fillStyle = LAYER_MARK[l.layer]; ctx.fillRect(3, y + 3, 5, LANE_H - 6);
      ctx.fillStyle = '#1d232b';
      ctx.save(); ctx.beginPath(); ctx.rect(0, y, LABEL_W - 4, LANE_H); ctx.clip();
      ctx.fillText(l.label, 12, y + LANE_H / 2); ctx.restore();
      const s = l.seg;
      // first segment ending after v0 (segments are sorted and disjoint)
      let lo = 0, hi = s.length / 4;
      while (lo < hi) { const m = (lo + hi) >> 1; if (s[m * 4 + 1] <= v0) lo = m + 1; else hi = m; }
      for (let k = lo * 4; k < s.length && s[k] < v1; k += 4) {
        const x0 = Math.max(LABEL_W, fx(s[k])), x1 = Math.min(LABEL_W + plotW, fx(s[k + 1]));
        ctx.globalAlpha = 0.15 + 0.85 * s[k + 3] / 100;
        ctx.fillStyle = colour(s[k + 2]);
        ctx.fillRect(x0, y + 1, Math.max(0.6, x1 - x0), LANE_H - 2);
      }
    }
    ctx.globalAlpha = 1;
    // marks
    const clampX = (x) => Math.min(LABEL_W + plotW, Math.max(LABEL_W, x));
    const span = (r, a, b) => {
      const x0 = clampX(fx(a)), x1 = clampX(fx(b));
      r.setAttribute('x', x0); r.setAttribute('width', Math.max(0, x1 - x0));
    };
    for (const m of marks) {
      const a = m.a;
      span(m.pw, a.pw[0], a.pw[1]);
      span(m.ew, a.ew[0], a.ew[1]);
      span(m.ep, a.start, a.end + 1);
      const x = fx(a.emitted);
      const vis = x >= LABEL_W - 3 && x <= LABEL_W + plotW + 3;
      m.mk.setAttribute('x', x - 3);
      m.mk.setAttribute('visibility', vis ? 'visible' : 'hidden');
      m.lb.setAttribute('x', x - 3);
      m.lb.setAttribute('visibility', vis ? 'visible' : 'hidden');
    }
    if (selected >= 0) {
      const a = D.actions[selected];
      for (const [r, b] of [[shadeP, a.pw], [shadeE, a.ew]]) {
        span(r, b[0], b[1] + 1); r.setAttribute('y', 16); r.setAttribute('height', h - 16); r.setAttribute('visibility', 'visible');
      }
    }
    const cx = fx(scrubFrame);
    cursor.setAttribute('x1', cx); cursor.setAttribute('x2', cx); cursor.setAttribute('y1', 12); cursor.setAttribute('y2', h);
    cursor.setAttribute('visibility', cx >= LABEL_W && cx <= LABEL_W + plotW ? 'visible' : 'hidden');
  }

  function setView(a, b) {
    const minSpan = Math.min(20, last - first);
    if (b - a < minSpan) { const c = (a + b) / 2; a = c - minSpan / 2; b = c + minSpan / 2; }
    const spanAll = last - first;
    if (b - a > spanAll) { a = first; b = last; }
    if (a < first) { b += first - a; a = first; }
    if (b > last) { a -= b - last; b = last; }
    v0 = Math.max(first, a); v1 = Math.max(v0 + 1, b);
    draw();
  }
  function zoom(factor, atFrame) {
    const c = atFrame === undefined ? (v0 + v1) / 2 : atFrame;
    setView(c - (c - v0) * factor, c + (v1 - c) * factor);
  }
  $('zoom-fit').addEventListener('click', () => setView(first, last));
  $('zoom-in').addEventListener('click', () => zoom(0.5));
  $('zoom-out').addEventListener('click', () => zoom(2));
  box.addEventListener('wheel', (ev) => {
    if (ev.offsetX < LABEL_W) return;
    ev.preventDefault();
    zoom(ev.deltaY > 0 ? 1.25 : 0.8, xf(ev.offsetX));
  }, { passive: false });
  let drag = null;
  canvas.addEventListener('mousedown', (ev) => { drag = { x: ev.clientX, v0, v1, moved: false }; });
  window.addEventListener('mousemove', (ev) => {
    if (!drag) return;
    const dx = ev.clientX - drag.x;
    if (Math.abs(dx) > 3) drag.moved = true;
    if (drag.moved) {
      const df = -dx / plotW * (drag.v1 - drag.v0);
      setView(drag.v0 + df, drag.v1 + df);
    }
  });
  window.addEventListener('mouseup', (ev) => {
    if (drag && !drag.moved && ev.target === canvas) {
      const r = canvas.getBoundingClientRect();
      const x = ev.clientX - r.left;
      if (x >= LABEL_W) setScrub(Math.round(xf(x)));
    }
    drag = null;
  });
  canvas.addEventListener('mousemove', (ev) => {
    if (drag && drag.moved) return;
    const r = canvas.getBoundingClientRect();
    const x = ev.clientX - r.left, y = ev.clientY - r.top;
    const i = Math.floor((y - TOP) / LANE_H);
    if (i < 0 || i >= lanes.length) { untip(); return; }
    const l = lanes[i];
    const layer = D.layers[l.layer];
    if (x < LABEL_W) { tip(ev, `${l.label}\n${layer} layer`); return; }
    const f = xf(x), s = l.seg;
    for (let k = 0; k < s.length; k += 4) {
      if (s[k] <= f && f < s[k + 1]) {
        tip(ev, `${predName(s[k + 2])}(${nodeName(l.s)}, ${nodeName(l.o)})\n${layer} layer, frames ${s[k]}\u2013${s[k + 1] - 1}\nconfidence ${(s[k + 3] / 100).toFixed(2)}`);
        return;
      }
    }
    tip(ev, `${l.label}: no relation at frame ${Math.floor(f)} (${layer})`);
  });
  canvas.addEventListener('mouseleave', untip);
  $('lane-filter').addEventListener('input', (ev) => {
    const q = ev.target.value.trim().toLowerCase();
    const m = q ? allLanes.filter((l) => l.text.includes(q)) : allLanes;
    lanes = m.slice(0, MAX_LANES);
    laneCount(m.length);
    draw();
  });
  function laneCount(n) {
    $('lane-count').textContent = T ? (n > MAX_LANES ? `${MAX_LANES} of ${n} lanes (filter to narrow)` : `${n} lanes`) : '';
  }
  laneCount(allLanes.length);
  {
    const used = new Set();
    for (const l of allLanes) for (let k = 2; k < l.seg.length; k += 4) used.add(l.seg[k]);
    const lg = $('legend');
    for (const p of [...used].sort((a, b) => a - b)) {
      const s = html('span', null, null, lg);
      const i = html('i', null, null, s); i.style.background = colour(p);
      s.appendChild(document.createTextNode(predName(p)));
    }
  }

  // ---- tooltip
  const tipEl = $('tooltip');
  function tip(ev, text) {
    tipEl.textContent = text; tipEl.hidden = false;
    const x = Math.min(ev.clientX + 14, window.innerWidth - tipEl.offsetWidth - 4);
    tipEl.style.left = x + 'px'; tipEl.style.top = (ev.clientY + 14) + 'px';
  }
  function untip() { tipEl.hidden = true; }
  function actionTip(a) {
    let s = `action ${a.index + 1}: ${a.schema}\n${a.trigger}, frames ${a.start}\u2013${a.end}, emitted at ${a.emitted}\nP: ${a.pre.join(', ')}\nE: ${a.add.join(', ')}`;
    if (a.del.length) s += `\nNE: ${a.del.map((x) => 'not ' + x).join(', ')}`;
    return s;
  }

  // ---- details
  const details = $('details');
  function list(parent, title, items, cls) {
    html('h4', title, null, parent);
    const ul = html('ul', null, cls, parent);
    for (const it of items) html('li', it, null, ul);
    if (!items.length) html('li', '(none)', 'none', ul);
  }
  function select(i) {
    selected = i;
    const a = D.actions[i];
    for (const m of marks) m.mk.classList.toggle('sel', m.a === a);
    details.replaceChildren();
    const d = html('div', null, 'action', details);
    d.dataset.index = i;
    const h = html('h3', `Action ${a.index + 1} `, null, d);
    const link = html('a', a.schema, 'schema-link', h);
    link.href = '#schema-' + a.schema;
    link.addEventListener('click', () => markSchema(a.schema, false));
    html('div', a.trigger, 'trigger', d);
    html('div', `episode frames ${a.start}\u2013${a.end}, emitted at ${a.emitted}, confidence ${a.confidence.toFixed(2)}`, 'frames', d);
    html('div', `P read in frames ${a.pw[0]}\u2013${a.pw[1]}, E in ${a.ew[0]}\u2013${a.ew[1]}` + (D.zeta !== null ? ` (zeta ${D.zeta})` : ''), 'windows', d);
    list(d, 'P (preconditions)', a.pre, 'pre');
    list(d, 'E (effects)', a.add, 'add');
    list(d, 'NE (negative effects: not ...)', a.del, 'del');
    list(d, 'binding', Object.entries(a.binding).map(([k, v]) => `${k} = ${v}`), 'binding');
    const r = D.phase2 && D.phase2.actions.find((x) => x.index === a.index);
    if (r) runDetails(r, d);
    setScrub(a.start);
    const m = (a.pw[0] + a.ew[1]) / 2, half = Math.max(v1 - v0, 1) / 2;
    if (a.pw[0] < v0 || a.ew[1] > v1) setView(m - half, m + half); else draw();
  }
  // How a skill run ended: `effects`, `policy`, `timeout` or `stalled`, and the bank's
  // own word when it said done.
  function ended(c) {
    const why = c.done_reason || '?';
    return c.bank_reason && c.bank_reason !== why ? `ended: ${why} (bank: ${c.bank_reason})` : `ended: ${why}`;
  }
  function runDetails(r, parent) {
    const d = html('div', null, 'run', parent);
    html('h4', 'Phase II', null, d);
    let o = r.outcome.replace(/_/g, ' ');
    if (r.missing.length) o += ': ' + r.missing.join(', ');
    if (r.reason) o += ': ' + r.reason;
    if (r.message) o += ': ' + r.message;
    html('div', `${o}; ${r.attempts} attempt(s); plan ${r.plan.join(', ') || '(none)'}`, 'outcome', d);
    const ul = html('ul', null, 'calls', d);
    for (const c of r.calls) {
      html('li', `try ${c.attempt + 1}: ${c.skill}, ${c.steps} steps, ${ended(c)}, effects ${c.effects_seen ? 'seen' : 'not seen'}`, null, ul);
    }
  }
  function markSchema(name, list) {
    for (const m of marks) m.mk.classList.toggle('hl', m.a.schema === name);
    for (const e of document.querySelectorAll('a.schema')) e.classList.toggle('sel', e.dataset.schema === name);
    if (!list) return;
    details.replaceChildren();
    const s = D.schemas.find((x) => x.name === name);
    html('h3', 'Schema ' + name, null, details);
    const ids = (s && s.actions) || [];
    html('div', `${ids.length} action(s) of this demonstration:`, null, details);
    const ul = html('ul', null, 'schema-actions', details);
    for (const i of ids) {
      const li = html('li', null, null, ul);
      const a = html('a', `${i + 1}. ${D.actions[i].trigger} [${D.actions[i].start}\u2013${D.actions[i].end}]`, null, li);
      a.href = '#';
      a.addEventListener('click', (ev) => { ev.preventDefault(); select(i); });
    }
  }
  for (const e of document.querySelectorAll('a.schema')) {
    e.addEventListener('click', (ev) => { ev.preventDefault(); markSchema(e.dataset.schema, true); });
  }

  // ---- objects
  const scrub = $('scrub');
  scrub.min = first; scrub.max = D.last; scrub.value = first;
  const scene = $('scene');
  const tracks = T ? T.tracks.map((t) => ({ id: t[0], s: t[1] })) : [];
  if (T) {
    const e = T.extent;
    scene.setAttribute('viewBox', `${e[0]} ${e[1]} ${Math.max(1, e[2])} ${Math.max(1, e[3])}`);
  } else {
    scene.style.display = 'none';
  }
  function setScrub(f) {
    scrubFrame = Math.max(first, Math.min(D.last, f));
    scrub.value = scrubFrame;
    renderScene();
    draw();
  }
  scrub.addEventListener('input', () => setScrub(Number(scrub.value)));
  function renderScene() {
    const f = scrubFrame;
    $('scrub-frame').textContent = `frame ${f}`;
    if (!T) return;
    scene.replaceChildren();
    let shown = 0;
    for (const t of tracks) {
      const s = t.s;
      let lo = 0, hi = s.length / 5;
      while (lo < hi) { const m = (lo + hi) >> 1; if (s[m * 5] <= f) lo = m + 1; else hi = m; }
      if (lo === 0) continue;
      const k = (lo - 1) * 5;
      if (s[k + 1] === null) continue;
      const n = nodes.get(t.id) || { name: 'node_' + t.id, agent: false };
      const g = svg('g', { class: 'track', 'data-id': t.id }, scene);
      svg('rect', { class: n.agent ? 'box agent' : 'box', x: s[k + 1], y: s[k + 2], width: s[k + 3] - s[k + 1], height: s[k + 4] - s[k + 2] }, g);
      const label = svg('text', { x: s[k + 1] + 2, y: s[k + 2] - 3 }, g);
      label.textContent = `${n.name} #${t.id}${n.agent ? ' (agent)' : ''}`;
      shown++;
    }
    const rel = $('relations-at');
    rel.replaceChildren();
    html('div', `${shown} objects in sight; refined relations at frame ${f}:`, 'dim', rel);
    let count = 0;
    for (const l of allLanes) {
      const s = l.seg;
      for (let k = 0; k < s.length; k += 4) {
        if (s[k] <= f && f < s[k + 1]) {
          if (count < 300) html('div', `${predName(s[k + 2])}(${nodeName(l.s)}, ${nodeName(l.o)}) ${(s[k + 3] / 100).toFixed(2)}`, null, rel);
          count++;
          break;
        }
        if (s[k] > f) break;
      }
    }
    if (count > 300) html('div', `... and ${count - 300} more`, 'dim', rel);
    if (count === 0) html('div', 'none yet: a relation is shown once state refinement confirms it (theta equal observations in a row), so the first frames after objects appear have none', 'note', rel);
  }
  {
    const tb = $('object-table');
    const hd = html('tr', null, null, tb);
    for (const c of ['object', 'track id', 'class', 'kind']) html('th', c, null, hd);
    for (const o of D.objects) {
      const tr = html('tr', null, null, tb);
      for (const c of o) html('td', String(c), null, tr);
    }
  }

  // ---- Phase II
  function phase2() {
    const root = $('phase2');
    const p = D.phase2;
    if (!p) { html('p', 'No Phase II result in the folder (grasp run --out results.json, or grasp demo --view).', 'note', root); return; }
    const total = p.actions.reduce((n, a) => n + a.calls.reduce((m, c) => m + Math.max(1, c.steps), 0), 0);
    const skipW = Math.max(1, total * 0.03);
    const width = Math.max(400, root.clientWidth || 800), H = 64;
    const s = svg('svg', { width, height: H, class: 'phase2-lane' }, root);
    let units = 0;
    for (const a of p.actions) units += a.calls.length ? a.calls.reduce((m, c) => m + Math.max(1, c.steps), 0) : skipW;
    const k = (width - 8) / Math.max(1, units);
    let x = 4;
    for (const a of p.actions) {
      const x0 = x;
      const g = svg('g', { class: 'run-action', 'data-index': a.index, 'data-outcome': a.outcome }, s);
      if (!a.calls.length) {
        const r = svg('rect', { class: 'skip', x, y: 22, width: Math.max(2, skipW * k - 2), height: 18 }, g);
        r.addEventListener('click', () => showRun(a));
        r.addEventListener('mousemove', (ev) => tip(ev, `${a.index + 1}. ${a.action}\n${a.outcome.replace(/_/g, ' ')} ${a.missing.join(', ')}`));
        r.addEventListener('mouseleave', untip);
        x += skipW * k;
      }
      for (const c of a.calls) {
        const w = Math.max(1, c.steps) * k;
        const r = svg('rect', { class: 'call ' + (c.effects_seen ? 'ok' : 'bad'), x, y: 22, width: Math.max(1, w - 1), height: 18, 'data-skill': c.skill }, g);
        r.addEventListener('click', () => showRun(a));
        r.addEventListener('mousemove', (ev) => tip(ev, `${a.index + 1}. ${c.skill} (try ${c.attempt + 1})\n${c.steps} steps, ${ended(c)}, effects ${c.effects_seen ? 'seen' : 'not seen'}`));
        r.addEventListener('mouseleave', untip);
        if (w > 60) { const t = svg('text', { x: x + 3, y: 35, fill: '#fff' }, g); t.textContent = c.skill; }
        x += w;
      }
      const lab = svg('text', { x: x0 + 1, y: 14, fill: a.outcome === 'done' ? '#1d232b' : '#d9534f' }, g);
      lab.textContent = `${a.index + 1}. ${a.outcome === 'done' ? 'done' : a.outcome.replace(/_/g, ' ')}${a.attempts > 1 ? ' (' + a.attempts + ' tries)' : ''}`;
      svg('line', { x1: x0, x2: x0, y1: 4, y2: 44, stroke: '#9aa3ad' }, g);
    }
    const note = html('p', `${p.actions.length} actions, ${p.actions.reduce((n, a) => n + a.calls.length, 0)} skill calls over ${total} control steps (the strip's axis: Phase II's control steps, each call as wide as its steps, not the demonstration's frames of the lanes above); green: the skill's effects were seen on the live graph, red: not; grey: skipped (preconditions not seen) or no skill.`, 'note', root);
    note.style.margin = '4px 0';
  }
  function showRun(r) {
    const i = D.actions.findIndex((a) => a.index === r.index);
    if (i >= 0) { select(i); return; }
    details.replaceChildren();
    html('h3', `Phase II action ${r.index + 1}`, null, details);
    html('div', r.action, 'trigger', details);
    runDetails(r, details);
  }

  phase2();
  renderScene();
  draw();
  window.addEventListener('resize', draw);
  window.graspView = { ready: true, ms: performance.now() - started, marks: marks.length, lanes: allLanes.length };
})();
