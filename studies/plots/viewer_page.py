"""The style and script of the view page (``studies.plots.viewer``): plotly.js draws, this
script moves the time. ``window.squadliftView`` exposes ``frames``, ``frame`` and
``setFrame(i)`` (a Promise); ``document.body.dataset.frame`` is the frame last drawn and
``dataset.ready`` is set once both plots are up."""

PAGE_STYLE = """
body { font-family: sans-serif; margin: 8px 16px; color: #222; }
h1 { font-size: 16px; font-weight: normal; margin: 4px 0; }
#view-scene { width: 100%; height: 560px; }
#controls { display: flex; align-items: center; gap: 12px; margin: 4px 0; }
#slider { flex: 1; }
#clock { font-family: monospace; min-width: 22em; }
#view-lower { width: 100%; height: 420px; }
"""

PAGE_SCRIPT = r"""
(function () {
  "use strict";
  const DATA = JSON.parse(document.getElementById("squadlift-data").textContent);
  const TIME = DATA.time, FRAMES = TIME.length, RUNS = DATA.runs;
  const EDGES = [[0,1],[1,2],[2,3],[3,0],[4,5],[5,6],[6,7],[7,4],[0,4],[1,5],[2,6],[3,7]];
  const TRAIL = 3.0, CUT_STUB = 0.2, CUT = 2, SLACK = 1;
  const ROPE_COLOURS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2",
                        "#7f7f7f", "#bcbd22", "#17becf"];
  const sceneDiv = document.getElementById("view-scene");
  const lowerDiv = document.getElementById("view-lower");
  const slider = document.getElementById("slider");
  const play = document.getElementById("play");
  const speed = document.getElementById("speed");
  const clock = document.getElementById("clock");

  function xyz(points) {  // [[x,y,z] | null, ...] -> {x, y, z} with gaps
    const out = {x: [], y: [], z: []};
    for (const p of points) {
      out.x.push(p ? p[0] : null); out.y.push(p ? p[1] : null); out.z.push(p ? p[2] : null);
    }
    return out;
  }
  function lerp(a, b, s) { return [a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]),
                                   a[2] + s * (b[2] - a[2])]; }
  function firstAtOrAfter(t) {
    let lo = 0, hi = FRAMES - 1;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (TIME[mid] < t) lo = mid + 1; else hi = mid; }
    return lo;
  }
  function lastAtOrBefore(t) {
    const k = firstAtOrAfter(t);
    return (k < FRAMES && TIME[k] <= t + 1e-9) ? k : Math.max(k - 1, 0);
  }

  // -- the scene: per run reference, path, box, ties, trails, quads, then one trace per rope
  const base = [];
  function sceneTraces(f) {
    const traces = [];
    RUNS.forEach(function (run, r) {
      const op = run.ghost ? 0.35 : 1.0, dash = run.ghost ? "dash" : "solid";
      const tag = run.label;
      base[r] = traces.length;
      traces.push(Object.assign({type: "scatter3d", mode: "lines", name: tag + ": reference",
        line: {color: "#444", width: 2, dash: "dash"}, opacity: op * 0.8,
        legendgroup: tag, showlegend: r === 0, hoverinfo: "skip"}, xyz(run.reference)));
      traces.push(Object.assign({type: "scatter3d", mode: "lines", name: tag + ": load",
        line: {color: run.colour, width: 4, dash: dash}, opacity: op, legendgroup: tag},
        xyz(run.load.slice(0, f + 1))));
      const box = [];
      for (const e of EDGES) { box.push(run.corners[f][e[0]], run.corners[f][e[1]], null); }
      traces.push(Object.assign({type: "scatter3d", mode: "lines", name: tag + ": box",
        line: {color: "#111", width: 5}, opacity: op, legendgroup: tag, showlegend: false,
        hoverinfo: "skip"}, xyz(box)));
      traces.push(Object.assign({type: "scatter3d", mode: "markers", name: tag + ": tie points",
        marker: {color: "#111", size: 3}, opacity: op, legendgroup: tag, showlegend: false},
        xyz(run.ties[f])));
      const t0 = firstAtOrAfter(TIME[f] - TRAIL), trail = [];
      for (let i = 0; i < run.n; i++) {
        for (let k = t0; k <= f; k++) trail.push(run.quads[k][i]);
        trail.push(null);
      }
      traces.push(Object.assign({type: "scatter3d", mode: "lines", name: tag + ": trails",
        line: {color: run.colour, width: 2}, opacity: op * 0.6, legendgroup: tag,
        showlegend: false, hoverinfo: "skip"}, xyz(trail)));
      const lost = run.motor_lost[f];
      traces.push(Object.assign({type: "scatter3d", mode: "markers", name: tag + ": quad-rotors",
        marker: {size: 5, color: lost.map(function (m) { return m ? "#d62728" : run.colour; }),
                 symbol: lost.map(function (m) { return m ? "x" : "circle"; })},
        opacity: op, legendgroup: tag, text: lost.map(function (m, i) {
          return "quad " + (i + 1) + (m ? " (motors lost)" : ""); }), hoverinfo: "text"},
        xyz(run.quads[f])));
      for (let i = 0; i < run.n; i++) {
        const tie = run.ties[f][i], quad = run.quads[f][i], state = run.state[f][i];
        const tension = run.tension[f][i];
        let points, line;
        if (state === CUT && tie && quad) {
          points = [tie, lerp(tie, quad, CUT_STUB), null, lerp(quad, tie, CUT_STUB), quad];
          line = {color: "#d62728", width: 5, dash: "dot"};
        } else if (state === SLACK) {
          points = [tie, quad];
          line = {color: "#8c8c8c", width: 3, dash: "dash"};
        } else {
          points = [tie, quad];
          line = {color: [tension, tension], colorscale: "Viridis", cmin: 0,
                  cmax: DATA.tension_max, width: 6,
                  showscale: r === 0 && i === 0,
                  colorbar: {title: {text: "tension (N)"}, len: 0.6, thickness: 14}};
        }
        traces.push(Object.assign({type: "scatter3d", mode: "lines",
          name: tag + ": rope " + (i + 1), line: line, opacity: op, legendgroup: tag,
          showlegend: false, text: ["rope " + (i + 1) + ": " + DATA.states[state] + ", " +
            (tension === null ? "?" : tension.toFixed(2)) + " N"],
          hoverinfo: "text"}, xyz(points)));
      }
    });
    return traces;
  }
  const R = DATA.range;
  const sceneLayout = {
    margin: {l: 0, r: 0, t: 0, b: 0}, uirevision: "keep", datarevision: 0,
    legend: {x: 0, y: 1, font: {size: 11}},
    scene: {xaxis: {title: {text: "x (m)"}, range: R[0]},
            yaxis: {title: {text: "y (m)"}, range: R[1]},
            zaxis: {title: {text: "z (m)"}, range: R[2]},
            aspectmode: "manual",
            aspectratio: (function () {
              const s = R.map(function (a) { return a[1] - a[0]; });
              const m = Math.max(s[0], s[1], s[2]);
              return {x: s[0] / m, y: s[1] / m, z: s[2] / m};
            })(),
            camera: {eye: {x: 1.4, y: -1.4, z: 0.8}}}
  };

  // -- the lower plots: tensions (top) and load position error (bottom), a cursor shape
  const lowerTraces = [], shapes = [{type: "line", xref: "x", yref: "paper", x0: TIME[0],
    x1: TIME[0], y0: 0, y1: 1, line: {color: "#ff7f0e", width: 2}}];
  const marked = new Set();
  RUNS.forEach(function (run) {
    const dash = run.ghost ? "dash" : "solid", op = run.ghost ? 0.55 : 1.0;
    for (let i = 0; i < run.n; i++) {
      lowerTraces.push({type: "scatter", mode: "lines", x: run.t, y: run.series_tension[i],
        name: run.label + ": |T" + (i + 1) + "|", line: {width: 1.3, dash: dash,
        color: ROPE_COLOURS[i % ROPE_COLOURS.length]}, opacity: op, xaxis: "x", yaxis: "y"});
    }
    lowerTraces.push({type: "scatter", mode: "lines", x: run.t, y: run.pos_err,
      name: run.label + ": load |e|", line: {width: 1.5, dash: dash, color: run.colour},
      opacity: op, xaxis: "x", yaxis: "y2"});
    for (const g of run.gusts) {
      const key = "g" + g.axis + g.centre;
      if (marked.has(key)) continue;
      marked.add(key);
      shapes.push({type: "rect", xref: "x", yref: "paper", x0: g.centre - g.width,
        x1: g.centre + g.width, y0: 0, y1: 1, fillcolor: "rgba(31, 119, 180, 0.10)",
        line: {width: 0}, layer: "below"});
    }
    for (const e of run.events) {
      const key = "e" + e.time + e.text;
      if (marked.has(key)) continue;
      marked.add(key);
      shapes.push({type: "line", xref: "x", yref: "paper", x0: e.time, x1: e.time, y0: 0,
        y1: 1, line: {color: "#d62728", width: 1.5, dash: "dot"}});
    }
  });
  const lowerLayout = {
    margin: {l: 60, r: 10, t: 10, b: 40}, shapes: shapes, hovermode: "x",
    xaxis: {title: {text: "t (s)"}, anchor: "y2"},
    yaxis: {title: {text: "rope tension (N)"}, domain: [0.45, 1]},
    yaxis2: {title: {text: "load |e| (m)"}, domain: [0, 0.35]},
    legend: {font: {size: 10}}
  };

  function happening(t) {
    const out = [];
    RUNS.forEach(function (run) {
      for (const g of run.gusts) {
        const s = "gust " + g.axis;
        if (Math.abs(t - g.centre) <= g.width && out.indexOf(s) < 0) out.push(s);
      }
      for (const e of run.events) {
        if (t >= e.time - 1e-9 && out.indexOf(e.text) < 0) out.push(e.text);
      }
    });
    return out;
  }

  let current = 0, busy = null, pending = null;
  function draw(f) {
    current = f;
    sceneLayout.datarevision += 1;
    const t = TIME[f];
    const what = happening(t);
    clock.textContent = "t = " + t.toFixed(2) + " s" + (what.length ? "  " + what.join(", ") : "");
    slider.value = String(f);
    return Promise.all([
      Plotly.react(sceneDiv, sceneTraces(f), sceneLayout),
      Plotly.relayout(lowerDiv, {"shapes[0].x0": t, "shapes[0].x1": t})
    ]).then(function () { document.body.dataset.frame = String(f); });
  }
  function setFrame(f) {  // the latest request wins; draws never overlap
    f = Math.max(0, Math.min(FRAMES - 1, Math.round(f)));
    if (busy) { pending = f; return busy; }
    busy = draw(f).then(function () {
      busy = null;
      if (pending !== null) { const next = pending; pending = null; return setFrame(next); }
    });
    return busy;
  }

  let playing = false, wallStart = 0, simStart = 0;
  function tick(now) {
    if (!playing) return;
    const t = simStart + (now - wallStart) / 1000 * Number(speed.value);
    if (t >= TIME[FRAMES - 1]) { setFrame(FRAMES - 1); stop(); return; }
    if (!busy) setFrame(lastAtOrBefore(t));
    requestAnimationFrame(tick);
  }
  function start() {
    if (current >= FRAMES - 1) current = 0;
    playing = true; play.textContent = "Pause";
    wallStart = performance.now(); simStart = TIME[current];
    requestAnimationFrame(tick);
  }
  function stop() { playing = false; play.textContent = "Play"; }
  play.addEventListener("click", function () { if (playing) stop(); else start(); });
  speed.addEventListener("change", function () {
    wallStart = performance.now(); simStart = TIME[current];
  });
  slider.addEventListener("input", function () { stop(); setFrame(Number(slider.value)); });

  const config = {responsive: true, displaylogo: false};
  Promise.all([
    Plotly.newPlot(sceneDiv, sceneTraces(0), sceneLayout, config),
    Plotly.newPlot(lowerDiv, lowerTraces, lowerLayout, config)
  ]).then(function () {
    lowerDiv.on("plotly_click", function (ev) {
      if (ev.points && ev.points.length) { stop(); setFrame(lastAtOrBefore(ev.points[0].x)); }
    });
    return draw(0);
  }).then(function () { document.body.dataset.ready = "1"; });

  window.squadliftView = {
    frames: FRAMES, time: TIME, setFrame: setFrame,
    get frame() { return current; }, play: start, pause: stop
  };
})();
"""
