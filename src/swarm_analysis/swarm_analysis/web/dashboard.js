// swarm-inspect dashboard: draws what the server (swarm_analysis.core.dashboard_server) sends
// over /ws: a snapshot on connect, then frames of what changed. No external scripts.
'use strict';

// belief colour: linear in p = P(f < 0.5) between these (swarm_analysis.core.dashboard)
const VIBRATING_RGB = [214, 39, 40];
const NON_VIBRATING_RGB = [31, 119, 180];
const TILE_ON = 'rgb(250,205,150)';
const TILE_OFF = 'rgb(232,232,232)';
const ROBOT_RADIUS_M = 0.0325;
const MARGIN_PX = 20;
const PALETTE = ['#1b9e77', '#d95f02', '#7570b3', '#e7298a', '#66a61e', '#e6ab02',
                 '#a6761d', '#666666', '#17becf', '#bcbd22'];
const BROADCASTS_KEPT = 200;

const S = {
  connected: false, frames: 0, mode: null, arena: null, robots: [], timeline: [],
  broadcasts: [], nBroadcasts: 0, simS: null, rtf: null, posesT: null, decided: 0,
  result: null, replay: null, drawn: [],
};

function beliefRgb(p) {
  if (p === null || p === undefined || !isFinite(p)) return [128, 128, 128];
  p = Math.min(1, Math.max(0, p));
  return VIBRATING_RGB.map((a, i) => Math.round(a + (NON_VIBRATING_RGB[i] - a) * p));
}
const css = (rgb) => `rgb(${rgb[0]},${rgb[1]},${rgb[2]})`;
const fmt = (x, d) => (x === null || x === undefined) ? '-' : x.toFixed(d);
const decisionText = (d) => ({'-1': 'undecided', 0: 'not vibrating', 1: 'vibrating'})[d];

// arena <-> canvas pixels: x to the right, y up, the arena square inside a margin
function transform(canvas) {
  const size = S.arena ? S.arena.size_m : 1.0;
  const scale = (canvas.width - 2 * MARGIN_PX) / size;
  return {
    scale, size,
    px: (x) => MARGIN_PX + x * scale,
    py: (y) => MARGIN_PX + (size - y) * scale,
    x: (px) => (px - MARGIN_PX) / scale,
    y: (py) => size - (py - MARGIN_PX) / scale,
  };
}

function drawArena() {
  const c = document.getElementById('arena');
  const g = c.getContext('2d');
  const T = transform(c);
  g.clearRect(0, 0, c.width, c.height);
  if (S.arena) {
    const n = S.arena.tiles, tile = S.arena.size_m / n;
    for (let row = 0; row < n; row++) {
      for (let col = 0; col < n; col++) {
        // Arena.msg: row counts from the edge with the largest y
        const y1 = S.arena.size_m - row * tile;
        g.fillStyle = S.arena.vibrating[row * n + col] ? TILE_ON : TILE_OFF;
        g.fillRect(T.px(col * tile) + 1, T.py(y1) + 1, tile * T.scale - 2, tile * T.scale - 2);
      }
    }
  }
  g.strokeStyle = '#333';
  g.lineWidth = 2;
  g.strokeRect(T.px(0), T.py(T.size), T.size * T.scale, T.size * T.scale);
  const r = ROBOT_RADIUS_M * T.scale;
  S.drawn = [];
  for (const rb of S.robots) {
    if (rb.x === null || rb.y === null) continue;
    const px = T.px(rb.x), py = T.py(rb.y);
    const rgb = beliefRgb(rb.belief);
    g.beginPath();
    g.arc(px, py, r, 0, 2 * Math.PI);
    g.fillStyle = css(rgb);
    g.fill();
    g.lineWidth = rb.decision === -1 ? 1 : 4;
    g.strokeStyle = '#111';
    g.stroke();
    if (rb.yaw !== null) {  // heading: from half the radius out to the rim (centre stays)
      const dx = Math.cos(rb.yaw), dy = -Math.sin(rb.yaw);
      g.beginPath();
      g.moveTo(px + 0.5 * r * dx, py + 0.5 * r * dy);
      g.lineTo(px + 1.6 * r * dx, py + 1.6 * r * dy);
      g.lineWidth = 3;
      g.stroke();
    }
    g.fillStyle = '#000';
    g.font = '12px sans-serif';
    g.fillText(String(rb.id) + (rb.decision === 1 ? ' V' : rb.decision === 0 ? ' N' : ''),
               px + r + 2, py - r);
    S.drawn.push({id: rb.id, px, py, belief: rb.belief, decision: rb.decision,
                  state_t: rb.state_t, yaw: rb.yaw});
  }
}

function drawTimeline() {
  const c = document.getElementById('timeline');
  const g = c.getContext('2d');
  const L = 40, R = 10, TOP = 10, B = 25;
  const w = c.width - L - R, h = c.height - TOP - B;
  const tMax = Math.max(10, S.simS || 0, S.replay ? S.replay.t1 : 0);
  const tx = (t) => L + w * t / tMax, ty = (p) => TOP + h * (1 - p);
  g.clearRect(0, 0, c.width, c.height);
  g.strokeStyle = '#999';
  g.lineWidth = 1;
  g.strokeRect(L, TOP, w, h);
  g.fillStyle = '#333';
  g.font = '11px sans-serif';
  g.fillText('p = 1', 2, ty(1) + 8);
  g.fillText('p = 0', 2, ty(0));
  g.fillText('0 s', L, c.height - 8);
  g.fillText(`${tMax.toFixed(0)} s`, L + w - 40, c.height - 8);
  g.setLineDash([4, 4]);
  g.beginPath(); g.moveTo(L, ty(0.5)); g.lineTo(L + w, ty(0.5)); g.stroke();
  g.setLineDash([]);
  const byRobot = {};
  for (const [t, id, p, d] of S.timeline) (byRobot[id] = byRobot[id] || []).push([t, p, d]);
  for (const id of Object.keys(byRobot)) {
    const pts = byRobot[id], colour = PALETTE[(id - 1) % PALETTE.length];
    g.strokeStyle = colour;
    g.lineWidth = 1.5;
    g.beginPath();
    pts.forEach(([t, p], i) => {
      if (p === null) return;
      if (i === 0) g.moveTo(tx(t), ty(p)); else g.lineTo(tx(t), ty(p));
    });
    g.stroke();
    let last = -1;
    for (const [t, p, d] of pts) {   // a decision change: a filled square
      if (d !== last && d !== -1 && p !== null) {
        g.fillStyle = colour;
        g.fillRect(tx(t) - 4, ty(p) - 4, 8, 8);
      }
      last = d;
    }
  }
  if (S.simS !== null) {
    g.strokeStyle = '#000';
    g.beginPath(); g.moveTo(tx(S.simS), TOP); g.lineTo(tx(S.simS), TOP + h); g.stroke();
  }
}

function renderPanels() {
  document.getElementById('mode').textContent = S.connected ? (S.mode || '') : 'disconnected';
  document.getElementById('clock').textContent = `t = ${fmt(S.simS, 1)} s`;
  document.getElementById('rtf').textContent = S.mode === 'replay'
    ? `replay x${S.replay ? S.replay.speed : '-'}` : `rtf ${fmt(S.rtf, 1)}`;
  document.getElementById('decided').textContent = `decided ${S.decided}/${S.robots.length}`;
  document.getElementById('result').textContent = S.result
    ? `trial over (${S.result.end_reason}): decision time ${fmt(S.result.decision_time, 1)} s,`
      + ` accuracy ${fmt(S.result.accuracy, 3)}` : '';
  const body = document.querySelector('#robots tbody');
  body.innerHTML = '';
  for (const rb of S.robots) {
    const tr = document.createElement('tr');
    const yaw = rb.yaw === null ? '-' : `${(rb.yaw * 180 / Math.PI).toFixed(0)} deg`;
    const cells = [rb.id, `${fmt(rb.x, 3)}, ${fmt(rb.y, 3)}`, yaw, fmt(rb.belief, 3),
                   decisionText(rb.decision) + (rb.decision_time === null ? ''
                     : ` at ${rb.decision_time.toFixed(1)} s`),
                   rb.own_observations, `${rb.msgs_sent} / ${rb.msgs_received}`];
    for (const v of cells) {
      const td = document.createElement('td');
      td.textContent = v;
      tr.appendChild(td);
    }
    tr.firstChild.style.color = PALETTE[(rb.id - 1) % PALETTE.length];
    body.appendChild(tr);
  }
  document.getElementById('n-broadcasts').textContent = `(${S.nBroadcasts})`;
  const ol = document.getElementById('broadcasts');
  ol.innerHTML = '';
  const kinds = ['observation', 'decision', 'soft'];
  for (const b of S.broadcasts.slice(-30).reverse()) {
    const li = document.createElement('li');
    li.textContent = `t ${b.t.toFixed(1)} s  robot ${b.sender} #${b.seq}: ${b.value}`
      + ` (${kinds[b.msg_kind] || b.msg_kind})`;
    ol.appendChild(li);
  }
  const ctl = document.getElementById('controls');
  ctl.hidden = S.mode !== 'replay';
  if (S.replay) {
    document.getElementById('play').textContent = S.replay.playing ? 'pause' : 'play';
    const seek = document.getElementById('seek');
    seek.min = S.replay.t0; seek.max = S.replay.t1;
    if (!seek.matches(':active')) seek.value = S.replay.t;
    document.getElementById('seek-label').textContent =
      `${S.replay.t.toFixed(1)} / ${S.replay.t1.toFixed(1)} s`;
    document.getElementById('speed').value = String(S.replay.speed);
  }
}

function take(doc) {
  if (doc.type === 'error') { console.warn(doc.error); return; }
  if (doc.type === 'snapshot') { S.timeline = []; S.broadcasts = []; S.arena = null; }
  if (doc.arena !== undefined && doc.arena !== null) S.arena = doc.arena;
  S.timeline.push(...doc.timeline);
  S.broadcasts.push(...doc.broadcasts);
  if (S.broadcasts.length > BROADCASTS_KEPT) S.broadcasts.splice(0, S.broadcasts.length - BROADCASTS_KEPT);
  Object.assign(S, {mode: doc.mode, robots: doc.robots, simS: doc.sim_s, rtf: doc.rtf,
                    posesT: doc.poses_t, decided: doc.decided, result: doc.result,
                    replay: doc.replay, nBroadcasts: doc.n_broadcasts});
  S.frames += 1;
  drawArena();
  drawTimeline();
  renderPanels();
}

let socket = null;
function connect() {
  socket = new WebSocket(`ws://${location.host}/ws`);
  socket.onopen = () => { S.connected = true; };
  socket.onmessage = (ev) => take(JSON.parse(ev.data));
  socket.onclose = () => { S.connected = false; renderPanels(); setTimeout(connect, 1000); };
}
const send = (cmd, value) => socket && socket.readyState === 1
  && socket.send(JSON.stringify({cmd, value}));

function setupControls() {
  const speed = document.getElementById('speed');
  for (const v of [0.25, 0.5, 1, 2, 4, 8, 16, 32, 64]) {
    const o = document.createElement('option');
    o.value = String(v); o.textContent = `x${v}`;
    speed.appendChild(o);
  }
  speed.onchange = () => send('speed', parseFloat(speed.value));
  document.getElementById('play').onclick = () =>
    send(S.replay && S.replay.playing ? 'pause' : 'play');
  const seek = document.getElementById('seek');
  seek.onchange = () => send('seek', parseFloat(seek.value));
}

// what the page drew, read back from the page itself (tests, tools): each robot's position
// from the canvas coordinates it was drawn at, and the colour of the canvas pixel at its centre
window.dashboardProbe = function () {
  const c = document.getElementById('arena');
  const g = c.getContext('2d');
  const T = transform(c);
  return {
    connected: S.connected, frames: S.frames, mode: S.mode, sim_s: S.simS, rtf: S.rtf,
    poses_t: S.posesT, decided: S.decided, arena: S.arena, replay: S.replay,
    timeline_points: S.timeline.length, n_broadcasts: S.nBroadcasts,
    clock_text: document.getElementById('clock').textContent,
    robots: S.drawn.map((d) => {
      const px = g.getImageData(Math.round(d.px), Math.round(d.py), 1, 1).data;
      return {id: d.id, x: T.x(d.px), y: T.y(d.py), yaw: d.yaw, belief: d.belief,
              decision: d.decision, state_t: d.state_t, rgb: [px[0], px[1], px[2]]};
    }),
  };
};
window.dashboardSend = send;

setupControls();
drawArena();
drawTimeline();
connect();
