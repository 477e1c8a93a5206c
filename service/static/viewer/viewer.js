// rolling-contacts plan viewer: plain JavaScript, no dependencies, no build step.
//
// Draws what `rolling-contacts animate` draws (controller/animate.py): both 3-R arms from
// their joint angles, the palms, the ball with a diameter marking phi_O, the contacts, the
// contact forces f_i (palm on ball) and their friction cones (half-angle atan(mu) about the
// inward normal n_i, coloured by the margin atan(mu) - |friction angle_i|, red outside),
// the desired path and the time. SI units and radians; world frame x right, y up.
"use strict";

(function () {
  // Arm geometry of Table 1 (Appendix B), as controller/arms.py robot1()/robot2() and
  // System.palm_half_length; tests/viewer checks these numbers against the Python ones.
  const ARMS = [
    { base: [0.0, 0.0], lengths: [0.203, 0.203, 0.093], branch: -1 },
    { base: [0.4, 0.0], lengths: [0.203, 0.203, 0.063], branch: 1 },
  ];
  const PALM_HALF_LENGTH = 0.075; // [m]
  const BALL_COLOUR = "#d5dde8"; // controller/animate.py BALL_COLOUR

  const $ = (id) => document.getElementById(id);
  const scene = $("scene"), plots = $("plots"), slider = $("slider"), playBtn = $("play");
  const statusEl = $("status");
  const state = { plan: null, k: 0, playing: false, t0: 0, wall0: 0, view: null, bg: null,
                  loaded: false, error: null, source: "" };

  function setStatus(text, isError) {
    statusEl.textContent = text;
    statusEl.classList.toggle("error", !!isError);
  }

  // ------------------------------------------------------------------ plan -> drawable
  function column(plan, name) {
    const v = plan[name];
    if (!Array.isArray(v)) throw new Error(`plan has no field "${name}" (is this a plan JSON?)`);
    return v;
  }

  function median(a) {
    const s = Float64Array.from(a).sort();
    const m = s.length >> 1;
    return s.length % 2 ? s[m] : 0.5 * (s[m - 1] + s[m]);
  }

  // Joint angles by the analytic inverse kinematics of controller/arms.py on the
  // simulator's elbow branches, palm centres by the rolling constraint of Section 2.3,
  // d_i = R (phi_O - phi_i) + c_i, with the contacts at the palm centres at t = 0.
  function inverseKinematics(pose, phi, R, arm, c) {
    const out = new Array(pose.length);
    for (let k = 0; k < pose.length; k++) {
      const [x, y, phiO] = pose[k];
      const p = phi[k], n = [Math.cos(p), Math.sin(p)], t = [-Math.sin(p), Math.cos(p)];
      const d = R * (phiO - p) + c;
      const E = [x - R * n[0] - d * t[0], y - R * n[1] - d * t[1]];
      const [l1, l2, l3] = arm.lengths;
      const dx = E[0] - l3 * n[0] - arm.base[0], dy = E[1] - l3 * n[1] - arm.base[1];
      const c2 = (dx * dx + dy * dy - l1 * l1 - l2 * l2) / (2 * l1 * l2);
      if (Math.abs(c2) > 1) throw new Error(`sample ${k} is out of reach of arm ${arm === ARMS[0] ? 1 : 2}`);
      const s2 = arm.branch * Math.sqrt(1 - c2 * c2);
      const th2 = Math.atan2(s2, c2);
      const th1 = Math.atan2(dy, dx) - Math.atan2(l2 * s2, l1 + l2 * c2);
      out[k] = [th1, th2, p - th1 - th2];
    }
    return out;
  }

  function jointPoints(theta, arm) {
    const pts = [arm.base.slice()];
    let a = 0;
    for (let j = 0; j < 3; j++) {
      a += theta[j];
      const q = pts[j];
      pts.push([q[0] + arm.lengths[j] * Math.cos(a), q[1] + arm.lengths[j] * Math.sin(a)]);
    }
    return pts;
  }

  function prepare(plan) {
    const t = column(plan, "t"), pose = column(plan, "pose");
    const c1 = column(plan, "contact1"), c2 = column(plan, "contact2");
    const fa1 = column(plan, "friction_angle1"), fa2 = column(plan, "friction_angle2");
    const margin = column(plan, "friction_margin");
    column(plan, "f1"); column(plan, "f2"); column(plan, "phi1"); column(plan, "phi2");
    if (t.length < 1) throw new Error("plan has no samples");
    const dist = [];
    for (let k = 0; k < t.length; k++) {
      dist.push(Math.hypot(c1[k][0] - pose[k][0], c1[k][1] - pose[k][1]));
      dist.push(Math.hypot(c2[k][0] - pose[k][0], c2[k][1] - pose[k][1]));
    }
    const R = median(dist);
    const cone = median(margin.map((m, k) => m + Math.max(Math.abs(fa1[k]), Math.abs(fa2[k]))));
    let theta1 = plan.theta1, theta2 = plan.theta2, arms = "from the plan's joint angles";
    if (!Array.isArray(theta1) || !Array.isArray(theta2)) {
      const cs = [plan.phi1, plan.phi2].map((phi) => -R * (pose[0][2] - phi[0]));
      theta1 = inverseKinematics(pose, plan.phi1, R, ARMS[0], cs[0]);
      theta2 = inverseKinematics(pose, plan.phi2, R, ARMS[1], cs[1]);
      arms = "by inverse kinematics";
    }
    const d = { plan, t, pose, R, cone, theta: [theta1, theta2], arms, n: t.length };
    d.view = worldView(d);
    return d;
  }

  // --------------------------------------------------------------------------- drawing
  function worldView(d) {
    let lo = [Infinity, Infinity], hi = [-Infinity, -Infinity];
    const grow = (p, r) => {
      lo = [Math.min(lo[0], p[0] - r), Math.min(lo[1], p[1] - r)];
      hi = [Math.max(hi[0], p[0] + r), Math.max(hi[1], p[1] + r)];
    };
    const step = Math.max(1, Math.floor(d.n / 40));
    for (let k = 0; k < d.n; k += step) {
      grow(d.pose[k], d.R);
      for (let i = 0; i < 2; i++) jointPoints(d.theta[i][k], ARMS[i]).forEach((p) => grow(p, 0));
    }
    const pad = 0.05, W = scene.width, H = scene.height - 30;
    const scale = Math.min(W / (hi[0] - lo[0] + 2 * pad), H / (hi[1] - lo[1] + 2 * pad));
    const cx = 0.5 * (lo[0] + hi[0]), cy = 0.5 * (lo[1] + hi[1]);
    return { scale, toPx: (p) => [W / 2 + (p[0] - cx) * scale, 30 + H / 2 - (p[1] - cy) * scale] };
  }

  function marginColour(margin, cone) {
    if (margin < 0) return "rgb(217,0,0)";
    // red -> yellow -> green as in matplotlib's RdYlGn
    const stops = [[215, 48, 39], [254, 224, 139], [26, 152, 80]];
    const u = Math.min(margin / cone, 1) * 2, i = Math.min(Math.floor(u), 1), f = u - i;
    const c = stops[i].map((v, j) => Math.round(v + f * (stops[i + 1][j] - v)));
    return `rgb(${c[0]},${c[1]},${c[2]})`;
  }

  function drawScene(d, k) {
    const g = scene.getContext("2d"), { toPx, scale } = d.view;
    const plan = d.plan;
    g.clearRect(0, 0, scene.width, scene.height);
    const line = (pts, colour, width, dash) => {
      g.beginPath();
      g.setLineDash(dash || []);
      pts.forEach((p, j) => { const q = toPx(p); if (j) g.lineTo(q[0], q[1]); else g.moveTo(q[0], q[1]); });
      g.strokeStyle = colour; g.lineWidth = width; g.stroke();
      g.setLineDash([]);
    };
    // desired path of the centre
    const step = Math.max(1, Math.floor(d.n / 600));
    const path = [];
    for (let j = 0; j < d.n; j += step) path.push(d.pose[j]);
    path.push(d.pose[d.n - 1]);
    line(path, "#777", 1, [5, 4]);
    // ball and its rotation mark (a diameter at phi_O, dot at its phi_O end)
    const [x, y, phiO] = d.pose[k], c = toPx([x, y]);
    g.beginPath(); g.arc(c[0], c[1], d.R * scale, 0, 2 * Math.PI);
    g.fillStyle = BALL_COLOUR; g.fill(); g.strokeStyle = "#4a5566"; g.lineWidth = 1.5; g.stroke();
    const u = [d.R * Math.cos(phiO), d.R * Math.sin(phiO)];
    line([[x - u[0], y - u[1]], [x + u[0], y + u[1]]], "#4a5566", 2);
    const m = toPx([x + u[0], y + u[1]]);
    g.beginPath(); g.arc(m[0], m[1], 3, 0, 2 * Math.PI); g.fillStyle = "#4a5566"; g.fill();
    const fmax = d.fmax || (d.fmax = Math.max(1e-9, ...["f1", "f2"].flatMap((f) =>
      plan[f].map((v) => Math.hypot(v[0], v[1])))));
    const fscale = 0.8 * d.R / fmax;
    const colours = ["#2f6db5", "#8a3ab9"];
    const margins = [];
    for (let i = 0; i < 2; i++) {
      const th = d.theta[i][k], pts = jointPoints(th, ARMS[i]);
      line(pts, colours[i], 5);
      pts.slice(0, 3).forEach((p) => {
        const q = toPx(p);
        g.beginPath(); g.arc(q[0], q[1], 3.5, 0, 2 * Math.PI); g.fillStyle = "#fff"; g.fill();
        g.strokeStyle = colours[i]; g.lineWidth = 1.5; g.stroke();
      });
      const phi = th[0] + th[1] + th[2], n = [Math.cos(phi), Math.sin(phi)], tg = [-n[1], n[0]];
      const E = pts[3];
      line([[E[0] - PALM_HALF_LENGTH * tg[0], E[1] - PALM_HALF_LENGTH * tg[1]],
            [E[0] + PALM_HALF_LENGTH * tg[0], E[1] + PALM_HALF_LENGTH * tg[1]]], "#000", 6);
      const P = plan["contact" + (i + 1)][k], f = plan["f" + (i + 1)][k];
      const margin = d.cone - Math.abs(plan["friction_angle" + (i + 1)][k]);
      margins.push(margin);
      const L = 0.9 * d.R, col = marginColour(margin, d.cone);
      const edge = (a) => [P[0] + L * (Math.cos(a) * n[0] + Math.sin(a) * tg[0]),
                           P[1] + L * (Math.cos(a) * n[1] + Math.sin(a) * tg[1])];
      const tri = [P, edge(-d.cone), edge(d.cone)].map(toPx);
      g.beginPath(); g.moveTo(...tri[0]); g.lineTo(...tri[1]); g.lineTo(...tri[2]); g.closePath();
      g.globalAlpha = 0.45; g.fillStyle = col; g.fill(); g.globalAlpha = 1;
      g.strokeStyle = col; g.lineWidth = 1.5; g.stroke();
      // force arrow from the contact point
      const a = toPx(P), b = toPx([P[0] + fscale * f[0], P[1] + fscale * f[1]]);
      const ang = Math.atan2(b[1] - a[1], b[0] - a[0]), h = 10;
      g.beginPath(); g.moveTo(a[0], a[1]); g.lineTo(b[0], b[1]);
      g.strokeStyle = "#c0392b"; g.lineWidth = 3; g.stroke();
      g.beginPath(); g.moveTo(b[0], b[1]);
      g.lineTo(b[0] - h * Math.cos(ang - 0.4), b[1] - h * Math.sin(ang - 0.4));
      g.lineTo(b[0] - h * Math.cos(ang + 0.4), b[1] - h * Math.sin(ang + 0.4));
      g.closePath(); g.fillStyle = "#c0392b"; g.fill();
      g.beginPath(); g.arc(a[0], a[1], 3.5, 0, 2 * Math.PI); g.fillStyle = "#000"; g.fill();
    }
    g.fillStyle = "#222"; g.font = "14px ui-monospace, monospace";
    g.fillText(`t = ${d.t[k].toFixed(3)} s`, 10, 20);
    const deg = (r) => (r * 180 / Math.PI).toFixed(1);
    g.font = "12px system-ui, sans-serif";
    g.fillText(`arms ${d.arms}; force scale 1 N = ${(1e3 * fscale).toFixed(1)} mm; ` +
               `friction cone atan(mu) = ${deg(d.cone)} deg`, 150, 20);
    return margins;
  }

  // plot panels: palm orientations, f_cc, friction angles, with a cursor at the slider
  const PANELS = [
    { title: "palm orientations phi1, phi2 - pi [rad]",
      series: [["phi1", (p, k) => p.phi1[k], "#2f6db5"], ["phi2 - pi", (p, k) => p.phi2[k] - Math.PI, "#8a3ab9"]] },
    { title: "critical contact force f_cc and f_cc^d [N], Eq. (19)", zero: true,
      series: [["f_cc", (p, k) => p.f_cc[k], "#c0392b"], ["f_cc^d", (p, k) => p.f_cc_desired[k], "#555", [4, 3]]] },
    { title: "friction angles n_i to f_i [deg], cone limits +-atan(mu)", cone: true,
      series: [["contact 1", (p, k) => p.friction_angle1[k] * 180 / Math.PI, "#2f6db5"],
               ["contact 2", (p, k) => p.friction_angle2[k] * 180 / Math.PI, "#8a3ab9"]] },
  ];
  const PLOT = { left: 60, right: 130, top: 8, gap: 28 };

  function panelBox(j) {
    const h = (plots.height - PLOT.top - PANELS.length * PLOT.gap) / PANELS.length;
    return { x0: PLOT.left, x1: plots.width - PLOT.right, y0: PLOT.top + PLOT.gap + j * (h + PLOT.gap) - 10, h };
  }

  function drawPlotBackground(d) {
    const bg = document.createElement("canvas");
    bg.width = plots.width; bg.height = plots.height;
    const g = bg.getContext("2d"), p = d.plan, t0 = d.t[0], t1 = d.t[d.n - 1] || t0 + 1;
    const step = Math.max(1, Math.floor(d.n / 1500));
    g.fillStyle = "#fff"; g.fillRect(0, 0, bg.width, bg.height);
    PANELS.forEach((panel, j) => {
      const b = panelBox(j);
      let lo = Infinity, hi = -Infinity;
      const vals = panel.series.map(([, f]) => {
        const v = [];
        for (let k = 0; k < d.n; k += step) v.push([d.t[k], f(p, k)]);
        v.forEach(([, y]) => { if (Number.isFinite(y)) { lo = Math.min(lo, y); hi = Math.max(hi, y); } });
        return v;
      });
      const coneDeg = d.cone * 180 / Math.PI;
      if (panel.cone) { lo = Math.min(lo, -coneDeg); hi = Math.max(hi, coneDeg); }
      if (panel.zero) lo = Math.min(lo, 0);
      if (!(hi > lo)) { lo -= 1; hi += 1; }
      const padY = 0.08 * (hi - lo); lo -= padY; hi += padY;
      const X = (t) => b.x0 + (t - t0) / (t1 - t0) * (b.x1 - b.x0);
      const Y = (y) => b.y0 + b.h - (y - lo) / (hi - lo) * b.h;
      panel.X = X; panel.Y = Y; panel.box = b;
      g.strokeStyle = "#bbb"; g.lineWidth = 1; g.strokeRect(b.x0, b.y0, b.x1 - b.x0, b.h);
      g.fillStyle = "#222"; g.font = "12px system-ui, sans-serif";
      g.fillText(panel.title, b.x0, b.y0 - 5);
      g.font = "10px system-ui, sans-serif";
      g.fillText(hi.toPrecision(3), 4, b.y0 + 9); g.fillText(lo.toPrecision(3), 4, b.y0 + b.h);
      if (j === PANELS.length - 1) {
        g.fillText(`${t0.toFixed(1)} s`, b.x0, b.y0 + b.h + 12);
        g.fillText(`${t1.toFixed(1)} s`, b.x1 - 24, b.y0 + b.h + 12);
      }
      if (panel.cone) {
        [coneDeg, -coneDeg].forEach((c) => {
          g.setLineDash([2, 3]); g.strokeStyle = "#000"; g.beginPath();
          g.moveTo(b.x0, Y(c)); g.lineTo(b.x1, Y(c)); g.stroke(); g.setLineDash([]);
        });
        g.fillText(`+-${coneDeg.toFixed(1)} deg: cone`, b.x1 + 6, b.y0 + b.h - 4);
      }
      panel.series.forEach(([name, , colour, dash], s) => {
        g.beginPath(); g.setLineDash(dash || []);
        vals[s].forEach(([tt, y], i) => { if (i) g.lineTo(X(tt), Y(y)); else g.moveTo(X(tt), Y(y)); });
        g.strokeStyle = colour; g.lineWidth = 1.5; g.stroke(); g.setLineDash([]);
        g.fillStyle = colour; g.font = "12px system-ui, sans-serif";
        g.fillText(name, b.x1 + 6, b.y0 + 14 + 15 * s);
      });
    });
    return bg;
  }

  function drawPlots(d, k) {
    const g = plots.getContext("2d");
    g.drawImage(state.bg, 0, 0);
    PANELS.forEach((panel) => {
      const x = panel.X(d.t[k]);
      g.strokeStyle = "#000"; g.lineWidth = 1; g.beginPath();
      g.moveTo(x, panel.box.y0); g.lineTo(x, panel.box.y0 + panel.box.h); g.stroke();
    });
  }

  function show(k) {
    const d = state.plan;
    if (!d) return;
    k = Math.max(0, Math.min(d.n - 1, Math.round(k)));
    state.k = k;
    slider.value = String(k);
    const margins = drawScene(d, k);
    drawPlots(d, k);
    const p = d.plan, deg = (r) => (r * 180 / Math.PI).toFixed(2).replace(/^-(0\.0+)$/, "$1");
    const status = Array.isArray(p.sample_status) ? p.sample_status[k] : "-";
    setStatus(`t = ${d.t[k].toFixed(3)} s  sample ${k}/${d.n - 1}  status ${status}  ` +
              `f_cc ${p.f_cc[k].toFixed(3)} N  friction angles ${deg(p.friction_angle1[k])}, ` +
              `${deg(p.friction_angle2[k])} deg  margins ${deg(margins[0])}, ${deg(margins[1])} deg`);
  }

  // ---------------------------------------------------------------------------- playing
  function tick(now) {
    if (!state.playing) return;
    const d = state.plan, speed = Number($("speed").value);
    const t = state.t0 + speed * (now - state.wall0) / 1000;
    if (t >= d.t[d.n - 1]) { show(d.n - 1); pause(); return; }
    let lo = 0, hi = d.n - 1; // nearest sample by bisection
    while (hi - lo > 1) { const mid = (lo + hi) >> 1; if (d.t[mid] <= t) lo = mid; else hi = mid; }
    show(t - d.t[lo] < d.t[hi] - t ? lo : hi);
    requestAnimationFrame(tick);
  }

  function play() {
    const d = state.plan;
    if (!d || state.playing) return;
    if (state.k >= d.n - 1) state.k = 0;
    state.playing = true; state.t0 = d.t[state.k]; state.wall0 = performance.now();
    playBtn.textContent = "pause";
    requestAnimationFrame(tick);
  }

  function pause() {
    state.playing = false;
    playBtn.textContent = "play";
  }

  // ---------------------------------------------------------------------------- loading
  function load(plan, source) {
    pause();
    let d;
    try {
      d = prepare(plan);
    } catch (err) {
      state.error = err.message;
      setStatus(`cannot show ${source}: ${err.message}`, true);
      return false;
    }
    state.plan = d; state.source = source; state.error = null;
    state.bg = drawPlotBackground(d);
    slider.max = String(d.n - 1); slider.disabled = false; playBtn.disabled = false;
    $("source").textContent = `${source}: ${d.n} samples over ${(d.t[d.n - 1] - d.t[0]).toFixed(2)} s, ` +
      `status ${plan.status}, ball R = ${d.R.toFixed(3)} m, mu = ${Math.tan(d.cone).toFixed(2)}`;
    show(0);
    state.loaded = true;
    return true;
  }

  async function postRequest(request, source) {
    setStatus(`planning ${source} (POST /v1/plans) ...`);
    const r = await fetch("/v1/plans", { method: "POST", headers: { "content-type": "application/json" },
                                          body: JSON.stringify(request) });
    const body = await r.json().catch(() => null);
    if (!r.ok) {
      const msg = body && body.error ? body.error.message : `HTTP ${r.status}`;
      state.error = msg;
      setStatus(`POST /v1/plans: ${msg}`, true);
      return false;
    }
    return load(body, source);
  }

  async function loadPaper() {
    const r = await fetch("/viewer/paper-request.json");
    return postRequest(await r.json(), "paper scenario (examples/paper.json)");
  }

  async function loadFile(file) {
    let doc;
    try {
      doc = JSON.parse(await file.text());
    } catch (err) {
      setStatus(`${file.name} is not JSON: ${err.message}`, true);
      return false;
    }
    if (doc && Array.isArray(doc.t)) return load(doc, file.name);
    if (doc && typeof doc === "object" && doc.trajectory) return postRequest(doc, file.name);
    setStatus(`${file.name}: neither a plan (no "t") nor a plan request (no "trajectory")`, true);
    return false;
  }

  slider.addEventListener("input", () => { pause(); show(Number(slider.value)); });
  playBtn.addEventListener("click", () => (state.playing ? pause() : play()));
  $("paper").addEventListener("click", () => loadPaper());
  $("file").addEventListener("change", (e) => { if (e.target.files[0]) loadFile(e.target.files[0]); });
  plots.addEventListener("click", (e) => {
    const d = state.plan;
    if (!d) return;
    const b = panelBox(0), rect = plots.getBoundingClientRect();
    const x = (e.clientX - rect.left) * plots.width / rect.width;
    const t = d.t[0] + (x - b.x0) / (b.x1 - b.x0) * (d.t[d.n - 1] - d.t[0]);
    pause();
    show(d.t.findIndex((tt) => tt >= t));
  });
  document.addEventListener("dragover", (e) => { e.preventDefault(); document.body.classList.add("dragging"); });
  document.addEventListener("dragleave", () => document.body.classList.remove("dragging"));
  document.addEventListener("drop", (e) => {
    e.preventDefault();
    document.body.classList.remove("dragging");
    if (e.dataTransfer.files[0]) loadFile(e.dataTransfer.files[0]);
  });

  // for scripts and tests: the state, the controls, and the geometry used to draw
  window.viewer = {
    get loaded() { return state.loaded; },
    get error() { return state.error; },
    get index() { return state.k; },
    get playing() { return state.playing; },
    get samples() { return state.plan ? state.plan.n : 0; },
    get arms() { return state.plan ? state.plan.arms : null; },
    get source() { return state.source; },
    show, play, pause, load, loadPaper, postRequest, ARMS, PALM_HALF_LENGTH,
    theta: (i, k) => state.plan.theta[i][k],
    worldToCanvas: (x, y) => state.plan.view.toPx([x, y]),
  };

  if (!new URLSearchParams(location.search).has("empty")) loadPaper();
  else setStatus("drop a plan or a plan request, or plan the paper scenario");
})();
