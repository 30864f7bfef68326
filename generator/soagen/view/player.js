// soagen animation player (soagen.view): plays SOAGEN (written by soagen/view/page.py)
// with plotly.js. A body's solid is placed at frame k as p + R v, R = Rz(yaw) Ry(pitch)
// Rx(roll) from the CSV's pose columns; window.soagenView lets a test set a frame and read
// the scene's traces back.
"use strict";
(function () {
  const D = SOAGEN;
  const n = D.t.length;
  const sceneDiv = document.getElementById("soagen-scene");
  const plotsDiv = document.getElementById("soagen-plots");
  const slider = document.getElementById("slider");
  const timeLabel = document.getElementById("time");
  const follow = document.getElementById("follow");
  const PALETTE = ["#4c78a8", "#f58518", "#54a24b", "#b279a2", "#e45756", "#72b7b2",
                   "#eeca3b", "#9d755d"];

  function rotation(yaw, pitch, roll) { // R = Rz(yaw) Ry(pitch) Rx(roll), rows
    const cy = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
    const cr = Math.cos(roll), sr = Math.sin(roll);
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]];
  }
  const byName = {};
  D.bodies.forEach(function (b) { byName[b.name] = b; });
  function pose(name, k) { // [p, R] of a body at frame k
    const P = byName[name].pose;
    return [[P[0][k], P[1][k], P[2][k]], rotation(P[3][k], P[4][k], P[5][k])];
  }
  function place(p, R, v) {
    return [p[0] + R[0][0] * v[0] + R[0][1] * v[1] + R[0][2] * v[2],
            p[1] + R[1][0] * v[0] + R[1][1] * v[1] + R[1][2] * v[2],
            p[2] + R[2][0] * v[0] + R[2][1] * v[1] + R[2][2] * v[2]];
  }

  // the solids: two meshes (links opaque, loads see-through), each body a range of vertices
  const meshes = [0, 1].map(function () {
    return {x: [], y: [], z: [], i: [], j: [], k: [], text: [], facecolor: []};
  });
  const ranges = {};
  D.bodies.forEach(function (b) {
    if (!b.vertices) { return; }
    const isLoad = b.load, mesh = meshes[isLoad ? 1 : 0];
    const first = mesh.x.length;
    ranges[b.name] = {trace: isLoad ? 1 : 0, first: first, count: b.vertices.length,
                      local: b.vertices};
    // a colour per arm (loads grey, wheels' tires dark)
    const color = isLoad ? "#8c8c8c" : b.kind === "cylinder" ? "#3a3a3a"
                                     : PALETTE[b.arm % PALETTE.length];
    b.vertices.forEach(function () { mesh.x.push(0); mesh.y.push(0); mesh.z.push(0);
                                     mesh.text.push(b.label); });
    b.triangles.forEach(function (t) {
      mesh.i.push(first + t[0]); mesh.j.push(first + t[1]); mesh.k.push(first + t[2]);
      mesh.facecolor.push(color);
    });
  });

  function solidsAt(k) { // [[x, y, z] of the links' mesh, of the loads' mesh]
    const out = meshes.map(function (m) {
      return [new Array(m.x.length), new Array(m.x.length), new Array(m.x.length)]; });
    Object.keys(ranges).forEach(function (name) {
      const r = ranges[name], pr = pose(name, k), o = out[r.trace];
      r.local.forEach(function (v, m) {
        const w = place(pr[0], pr[1], v);
        o[0][r.first + m] = w[0]; o[1][r.first + m] = w[1]; o[2][r.first + m] = w[2];
      });
    });
    return out;
  }
  function segments(list, k) { // [[a, b], ...] world points -> x, y, z with gaps
    const x = [], y = [], z = [];
    list.forEach(function (s) {
      x.push(s[0][0], s[1][0], null); y.push(s[0][1], s[1][1], null);
      z.push(s[0][2], s[1][2], null);
    });
    return [x, y, z];
  }
  const L = D.axis_length;
  function axesAt(k) {
    return segments(D.axes.map(function (a) {
      const pr = pose(a.body, k), h = a.axis.map(function (c) { return c * L / 2; });
      return [place(pr[0], pr[1], h.map(function (c) { return -c; })), place(pr[0], pr[1], h)];
    }), k);
  }
  function graspAxisAt(column, k) {
    return segments(D.grasps.map(function (g) {
      const pr = pose(g.body, k), R = g.rotation;
      const tip = [0, 1, 2].map(function (r) { return g.position[r] + L * R[r][column]; });
      return [place(pr[0], pr[1], g.position), place(pr[0], pr[1], tip)];
    }), k);
  }
  function forcesAt(k) { // arrows from the contact point, F * force_scale long, with a head
    const list = [];
    D.contacts.forEach(function (c) {
      const a = [c.point[0][k], c.point[1][k], c.point[2][k]];
      const f = [c.force[0][k], c.force[1][k], c.force[2][k]].map(function (v) {
        return v * D.force_scale; });
      const b = [a[0] + f[0], a[1] + f[1], a[2] + f[2]];
      list.push([a, b]);
      const len = Math.hypot(f[0], f[1], f[2]);
      if (len > 0) { // two barbs in the plane of the arrow and world x (or y)
        const u = f.map(function (v) { return v / len; });
        let s = [u[1] * 0 - u[2] * 1, u[2] * 0 - u[0] * 0, u[0] * 1 - u[1] * 0]; // u x y
        const sn = Math.hypot(s[0], s[1], s[2]) || 1;
        s = s.map(function (v) { return v / sn; });
        [-1, 1].forEach(function (sign) {
          list.push([b, [0, 1, 2].map(function (r) {
            return b[r] - 0.15 * len * u[r] + sign * 0.08 * len * s[r]; })]);
        });
      }
    });
    return segments(list, k);
  }

  // the scene's traces: solids, joint axes, grasp frames x y z, contact forces, ground
  const traces = meshes.map(function (m, g) {
    return {type: "mesh3d", name: g ? "loads" : "links", x: m.x, y: m.y, z: m.z, i: m.i,
            j: m.j, k: m.k, facecolor: m.facecolor, text: m.text, hoverinfo: "text",
            flatshading: true, opacity: g ? 0.45 : 1, showlegend: true,
            lighting: {ambient: 0.6, diffuse: 0.7}};
  }).concat([
    {type: "scatter3d", mode: "lines", name: "joint axes", line: {color: "#222", width: 4},
     x: [], y: [], z: [], hoverinfo: "skip"},
    {type: "scatter3d", mode: "lines", name: "grasp x", line: {color: "#d62728", width: 5},
     x: [], y: [], z: [], hoverinfo: "skip"},
    {type: "scatter3d", mode: "lines", name: "grasp y", line: {color: "#2ca02c", width: 5},
     x: [], y: [], z: [], hoverinfo: "skip"},
    {type: "scatter3d", mode: "lines", name: "grasp z", line: {color: "#1f77b4", width: 5},
     x: [], y: [], z: [], hoverinfo: "skip"},
    {type: "scatter3d", mode: "lines", name: "contact forces", line: {color: "#c00000", width: 6},
     x: [], y: [], z: [], hoverinfo: "skip"},
    {type: "surface", name: D.ground.label, x: D.ground.x, y: D.ground.y, z: D.ground.z,
     showscale: false, opacity: 0.55, colorscale: [[0, "#c9c2a8"], [1, "#e8e2cc"]],
     hoverinfo: "skip"},
  ]);
  // a trace with nothing to show is hidden (and out of the legend)
  [meshes[0].x.length, meshes[1].x.length, D.axes.length, D.grasps.length, D.grasps.length,
   D.grasps.length, D.contacts.length].forEach(function (count, m) {
    if (!count) { traces[m].visible = false; }
  });
  const MOVING = [0, 1, 2, 3, 4, 5, 6];
  function movingAt(k) {
    const parts = solidsAt(k).concat([axesAt(k), graspAxisAt(0, k), graspAxisAt(1, k),
                   graspAxisAt(2, k), forcesAt(k)]);
    return {x: parts.map(function (p) { return p[0]; }), y: parts.map(function (p) { return p[1]; }),
            z: parts.map(function (p) { return p[2]; })};
  }

  // axis ranges: the whole run, or a window around the followed body (follow camera)
  const lo = D.bounds[0], hi = D.bounds[1], S = D.size;
  const gz = D.ground.z.flat();
  const zlo = Math.min(lo[2] - 0.3 * S, Math.min.apply(null, gz)), zhi = hi[2] + 0.4 * S;
  const tracked = D.bodies.find(function (b) { return b.load; }) ||
                  D.bodies.find(function (b) { return b.vertices; }) || D.bodies[0];
  const travel = Math.hypot(hi[0] - lo[0], hi[1] - lo[1]);
  follow.checked = travel > 3 * S;
  function ranges3(k) {
    let r;
    if (follow.checked && tracked) {
      const P = tracked.pose, w = 0.9 * S;
      r = [[P[0][k] - w, P[0][k] + w], [P[1][k] - w, P[1][k] + w], [zlo, Math.max(zhi, zlo + w)]];
    } else {
      r = [[lo[0] - 0.3 * S, hi[0] + 0.3 * S], [lo[1] - 0.3 * S, hi[1] + 0.3 * S], [zlo, zhi]];
    }
    const span = r.map(function (a) { return a[1] - a[0]; }), m = Math.max.apply(null, span);
    return {"scene.xaxis.range": r[0], "scene.yaxis.range": r[1], "scene.zaxis.range": r[2],
            "scene.aspectratio": {x: span[0] / m, y: span[1] / m, z: span[2] / m}};
  }
  const sceneLayout = {
    margin: {l: 0, r: 0, t: 0, b: 0}, showlegend: true, legend: {x: 0, y: 1},
    uirevision: "keep",
    scene: {aspectmode: "manual", xaxis: {title: {text: "x (m)"}},
            yaxis: {title: {text: "y (m)"}}, zaxis: {title: {text: "z (m)"}},
            camera: {eye: {x: -1.15, y: -1.35, z: 0.75}}},
  };

  // the plot panels: the panels' columns at the frames' rows; the time cursor is a
  // line (a dot on a panel against another column) laid over the plot, not a plotly shape,
  // so that moving it redraws nothing
  const C = D.columns, panels = D.panels, np_ = panels.length;
  const plotTraces = [], cursors = [];
  const plotLayout = {margin: {l: 55, r: 10, t: 10, b: 35}, showlegend: true,
                      hovermode: "closest"};
  // stacked panels, a wider gap under those whose x axis has a title
  const titled = panels.map(function (p, m) {
    return p.x !== "t" || m === np_ - 1 || panels[m + 1].x !== "t"; });
  const gaps = titled.slice(0, -1).map(function (t) { return t ? 0.1 : 0.045; });
  const h = (1 - gaps.reduce(function (a, b) { return a + b; }, 0)) / Math.max(np_, 1);
  let top = 1;
  panels.forEach(function (p, m) {
    const ax = m === 0 ? "" : String(m + 1);
    if (m > 0) { top -= h + gaps[m - 1]; }
    const title = titled[m] ? (p.x === "t" ? "t (s)" : p.x) : "";
    plotLayout["xaxis" + ax] = {anchor: "y" + ax,
                                title: {text: title, font: {size: 11}, standoff: 2}};
    plotLayout["yaxis" + ax] = {anchor: "x" + ax, domain: [top - h, top]};
    const legend = "legend" + (m === 0 ? "" : String(m + 1));
    plotLayout[legend] = {x: 1, xanchor: "right", y: top, yanchor: "top",
                          bgcolor: "rgba(255,255,255,0.6)", font: {size: 9}};
    p.y.forEach(function (name) {
      plotTraces.push({type: "scatter", mode: "lines", name: name, x: C[p.x], y: C[name],
                       xaxis: "x" + ax, yaxis: "y" + ax, legend: legend, line: {width: 1.5}});
      if (p.x !== "t") { cursors.push({ax: ax, x: p.x, y: name, dot: true}); }
    });
    if (p.x === "t") { cursors.push({ax: ax, x: "t", y: null, dot: false}); }
  });
  plotsDiv.style.position = "relative";
  cursors.forEach(function (c) {
    c.el = document.createElement("div");
    c.el.className = c.dot ? "cursor-dot" : "cursor-line";
    c.el.style.cssText = "position:absolute;pointer-events:none;background:#c00;" +
      (c.dot ? "width:9px;height:9px;border-radius:5px" : "width:2px");
    plotsDiv.appendChild(c.el);
  });
  function placeCursors(k) {
    const full = plotsDiv._fullLayout, r = k;  // the panels hold the frames' rows
    if (!full) { return; }
    cursors.forEach(function (c) {
      const xa = full["xaxis" + c.ax], ya = full["yaxis" + c.ax];
      if (!xa || !ya) { return; }
      const px = xa._offset + xa.l2p(c.x === "t" ? D.t[k] : C[c.x][r]);
      if (c.dot) {
        const py = ya._offset + ya.l2p(C[c.y][r]);
        c.el.style.left = (px - 4.5) + "px"; c.el.style.top = (py - 4.5) + "px";
        c.el.style.display = isFinite(px) && isFinite(py) ? "block" : "none";
      } else {
        c.el.style.left = (px - 1) + "px"; c.el.style.top = ya._offset + "px";
        c.el.style.height = ya._length + "px";
        c.el.style.display = isFinite(px) ? "block" : "none";
      }
    });
  }

  // the player
  let rangesSet = false, current = 0, busy = null, playing = false, clock = 0, last = null;
  function render(k) {
    placeCursors(k);
    if (follow.checked || !rangesSet) {
      rangesSet = !follow.checked;
      return Plotly.update(sceneDiv, movingAt(k), ranges3(k), MOVING);
    }
    return Plotly.restyle(sceneDiv, movingAt(k), MOVING);
  }
  function setFrame(k) {
    current = Math.max(0, Math.min(n - 1, Math.round(k)));
    slider.value = String(current);
    timeLabel.textContent = "t = " + D.t[current].toFixed(3) + " s (frame " + (current + 1) +
                            " of " + n + ")";
    busy = (busy || Promise.resolve()).then(function () { return render(current); });
    return busy;
  }
  function nearest(t) {
    let a = 0, b = n - 1;
    while (b - a > 1) { const m = (a + b) >> 1; if (D.t[m] <= t) { a = m; } else { b = m; } }
    return Math.abs(D.t[b] - t) < Math.abs(D.t[a] - t) ? b : a;
  }
  function tick(now) {
    if (!playing) { return; }
    if (last !== null) { clock += (now - last) / 1000 * parseFloat(document.getElementById("speed").value); }
    last = now;
    const k = Math.min(n - 1, nearest(D.t[0] + clock));
    const go = function () {
      if (k !== current) { setFrame(k); }
      if (k >= n - 1) { playing = false; document.getElementById("play").textContent = "play"; return; }
      requestAnimationFrame(tick);
    };
    (busy || Promise.resolve()).then(go);
  }
  document.getElementById("play").addEventListener("click", function () {
    playing = !playing;
    this.textContent = playing ? "pause" : "play";
    if (playing) {
      if (current >= n - 1) { setFrame(0); }
      clock = D.t[current] - D.t[0]; last = null; requestAnimationFrame(tick);
    }
  });
  slider.max = String(n - 1);
  slider.addEventListener("input", function () { setFrame(parseInt(slider.value, 10)); });
  follow.addEventListener("change", function () { rangesSet = false; setFrame(current); });

  const notes = [];
  if (D.incomplete) { notes.push("INCOMPLETE: " + D.incomplete); }
  if (D.frame_rows.length < D.rows) {
    notes.push("every " + (D.frame_rows[1] - D.frame_rows[0]) + "th of " + D.rows + " rows shown");
  }
  document.getElementById("note").textContent = notes.join("; ");
  document.getElementById("legend").textContent = D.force_scale > 0 ?
    "force arrows: 1 m = " + (1 / D.force_scale).toPrecision(3) + " N" : "";

  window.soagenView = {
    frames: n,
    rows: D.rows,
    frameRows: D.frame_rows,
    ranges: ranges,
    setFrame: setFrame,
    frame: function () { return current; },
    scene: sceneDiv,
    plots: plotsDiv,
    ready: Promise.all([
      Plotly.newPlot(sceneDiv, traces, sceneLayout, {responsive: true, displaylogo: false}),
      np_ ? Plotly.newPlot(plotsDiv, plotTraces, plotLayout, {responsive: true, displaylogo: false})
          : Promise.resolve(),
    ]).then(function () {
      if (np_) {
        plotsDiv.on("plotly_click", function (ev) { // a click on a panel against t sets t
          const pt = ev.points && ev.points[0];
          if (pt && pt.data && pt.data.x === C.t) { setFrame(nearest(pt.x)); }
        });
        plotsDiv.on("plotly_afterplot", function () { placeCursors(current); });
      }
      return setFrame(0);
    }),
  };
})();
