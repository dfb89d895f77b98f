/* certexplain view: draws what the server (or, in a static page, the embedded data) answers.
   Nothing here decides or explains: every decision, explanation and answer comes from the
   envelope's engines. */
(function () {
  "use strict";
  var SVG = "http://www.w3.org/2000/svg";
  var DATA = JSON.parse(document.getElementById("certexplain-data").textContent);
  var O = DATA.overview;
  var STATIC = DATA.mode === "static";
  var colour = {};
  O.behaviours.forEach(function (b) { colour[b.id] = b.colour; });
  var state = { t: null, stretch: null, tickSeq: 0 };

  function el(tag, attrs, text) {
    var e = document.createElement(tag);
    for (var k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = text;
    return e;
  }
  function sv(tag, attrs, text) {
    var e = document.createElementNS(SVG, tag);
    for (var k in attrs || {}) e.setAttribute(k, attrs[k]);
    if (text !== undefined && text !== null) e.textContent = text;
    return e;
  }
  function fmt(v, d) {
    if (v === null || v === undefined) return "-";
    if (typeof v === "number") return String(Math.round(v * Math.pow(10, d || 2)) / Math.pow(10, d || 2));
    return String(v);
  }
  function clear(node) { while (node.firstChild) node.removeChild(node.firstChild); }

  /* ---- header -------------------------------------------------------------------- */
  document.getElementById("meta").textContent = O.trace + ": envelope " + O.envelope + " " + O.version +
    " (digest " + String(O.digest).slice(0, 12) + "), " + O.ticks + " ticks, t = " + fmt(O.span[0]) +
    " to " + fmt(O.span[1]) + " s" + (STATIC ? " (static page)" : "");
  var notes = (O.notes || []).concat(O.warnings || []);
  if (notes.length) {
    var n = document.getElementById("notes");
    n.hidden = false;
    n.textContent = notes.join(" ");
  }

  /* ---- timeline ------------------------------------------------------------------ */
  var timeline = document.getElementById("timeline");
  var span = Math.max(O.span[1] - O.span[0], 1e-9);
  O.stretches.forEach(function (s, i) {
    var li = el("li");
    li.style.flex = String(Math.max((s.t_end - s.t_start) / span * 100, 0.01)) + " 1 4.5rem";
    var b = el("button", {
      type: "button", "data-behaviour": s.behaviour, "data-t-start": String(s.t_start),
      "data-t-end": String(s.t_end), "data-binding": s.binding.join(" "), "data-index": String(i),
      "aria-pressed": "false",
      "aria-label": s.behaviour + " from t = " + fmt(s.t_start) + " s to " + fmt(s.t_end) + " s" +
        (s.binding.length ? ", binding " + s.binding.join(", ") : "")
    });
    b.style.background = colour[s.behaviour] || "#bbb";
    if (s.decided !== s.behaviour) {        /* the trace says one thing, its state decides another */
      b.setAttribute("data-decided", s.decided);
      b.setAttribute("aria-label", b.getAttribute("aria-label") + "; recorded, but its state decides " + s.decided);
    }
    b.appendChild(el("span", { "class": "b" }, s.behaviour + (s.decided !== s.behaviour ? " \u26a0" : "")));
    b.appendChild(el("span", { "class": "t" }, "t = " + fmt(s.t_start) + " s"));
    b.addEventListener("click", function () { select(s.t_start, i); });
    b.addEventListener("keydown", function (ev) {
      var to = ev.key === "ArrowRight" ? i + 1 : ev.key === "ArrowLeft" ? i - 1 : null;
      if (to === null || to < 0 || to >= O.stretches.length) return;
      ev.preventDefault();
      var next = timeline.querySelector('button[data-index="' + to + '"]');
      next.focus();
      select(O.stretches[to].t_start, to);
    });
    li.appendChild(b);
    timeline.appendChild(li);
  });

  function stretchAt(t) {
    var k = 0;
    for (var i = 0; i < O.stretches.length; i++) if (O.stretches[i].t_start <= t) k = i;
    return k;
  }

  document.getElementById("at-form").addEventListener("submit", function (ev) {
    ev.preventDefault();
    var v = parseFloat(document.getElementById("at").value);
    if (isFinite(v)) select(v, stretchAt(v));
  });

  /* ---- margins over time --------------------------------------------------------- */
  var MW = 1000, LEFT = 190, RIGHT = 990, ROW = 38, TOP = 24;
  var margins = document.getElementById("margins");
  var cids = O.constraints, ts = O.margins.t;
  var MH = TOP + ROW * cids.length + 22;
  margins.setAttribute("viewBox", "0 0 " + MW + " " + MH);
  function xOf(t) { return LEFT + (t - O.span[0]) / span * (RIGHT - LEFT); }
  function tOf(x) { return O.span[0] + (x - LEFT) / (RIGHT - LEFT) * span; }
  O.stretches.forEach(function (s) {
    var x0 = xOf(s.t_start), x1 = Math.max(xOf(s.t_end), x0 + 1);
    margins.appendChild(sv("rect", { x: x0, y: 4, width: x1 - x0, height: 14, fill: colour[s.behaviour] || "#bbb" }));
    margins.appendChild(sv("rect", { x: x0, y: TOP, width: x1 - x0, height: ROW * cids.length,
      fill: colour[s.behaviour] || "#bbb", "fill-opacity": "0.15" }));
  });
  margins.appendChild(sv("text", { x: LEFT - 8, y: 15, "text-anchor": "end", "font-size": 12 }, "behaviour"));
  cids.forEach(function (c, r) {
    var ys = O.margins.series[c], y0 = TOP + r * ROW, lo = 0, hi = 0;
    ys.forEach(function (v) { if (typeof v === "number") { lo = Math.min(lo, v); hi = Math.max(hi, v); } });
    if (hi - lo < 1e-12) { hi = lo + 1; }
    var yOf = function (v) {            /* an infinite margin (trace JSON "Infinity") at the row's edge */
      if (v === "Infinity") return y0 + 4;
      if (v === "-Infinity") return y0 + ROW - 4;
      return y0 + ROW - 4 - (v - lo) / (hi - lo) * (ROW - 8);
    };
    var g = sv("g", { "data-constraint": c });
    g.appendChild(sv("text", { x: LEFT - 8, y: y0 + ROW / 2 + 4, "text-anchor": "end", "font-size": 12 }, c));
    g.appendChild(sv("line", { x1: LEFT, x2: RIGHT, y1: yOf(0), y2: yOf(0), stroke: "#000", "stroke-width": 0.8 }));
    var all = "", neg = "", pa = false, pn = false;
    ys.forEach(function (v, i) {
      if (v === null) { pa = pn = false; return; }
      var p = xOf(ts[i]).toFixed(1) + " " + yOf(v).toFixed(1);
      all += (pa ? " L" : " M") + p; pa = true;
      if (v === "-Infinity" || v < 0) { neg += (pn ? " L" : " M") + p; pn = true; } else pn = false;
    });
    if (all) g.appendChild(sv("path", { d: all, fill: "none", stroke: "#1a237e", "stroke-width": 1.4 }));
    if (neg) g.appendChild(sv("path", { d: neg, fill: "none", stroke: "#c62828", "stroke-width": 2.4 }));
    margins.appendChild(g);
  });
  for (var k = 0; k <= 5; k++) {
    var tt = O.span[0] + span * k / 5;
    margins.appendChild(sv("text", { x: xOf(tt), y: MH - 6, "text-anchor": "middle", "font-size": 11 }, fmt(tt, 1) + " s"));
  }
  var cursor = sv("line", { y1: 2, y2: TOP + ROW * cids.length, stroke: "#000", "stroke-dasharray": "4 3",
    "stroke-width": 1.5, visibility: "hidden", id: "margins-cursor" });
  margins.appendChild(cursor);
  margins.addEventListener("click", function (ev) {
    var box = margins.getBoundingClientRect();
    var x = (ev.clientX - box.left) / box.width * MW;
    if (x < LEFT || x > RIGHT) return;
    var t = tOf(x);
    select(t, stretchAt(t));
  });

  /* ---- the map ------------------------------------------------------------------- */
  var map = document.getElementById("map");
  var MS = 600;
  function label(x, y, text, attrs) {
    var a = { x: x + 11, y: y, "font-size": 12 };
    if (x > MS - 110) { a.x = x - 11; a["text-anchor"] = "end"; }
    for (var k in attrs || {}) a[k] = attrs[k];
    return sv("text", a, text);
  }
  function drawMap(scene) {
    clear(map);
    var legend = document.getElementById("map-legend");
    clear(legend);
    var cap = document.getElementById("map-caption");
    if (!scene) { cap.textContent = O.map ? "" : "This envelope declares no positions to map."; return; }
    if (scene.error) { cap.textContent = scene.error; return; }
    cap.textContent = scene.caption.join(" | ") + (scene.missing.length ? " | not drawn (unusable): " + scene.missing.join(", ") : "");
    var b = scene.bounds, s = MS / (b[1] - b[0]);
    map.setAttribute("viewBox", "0 0 " + MS + " " + MS);
    var X = function (x) { return (x - b[0]) * s; }, Y = function (y) { return (b[3] - y) * s; };
    var grid = sv("g", { "class": "grid" });
    var step = Math.pow(10, Math.floor(Math.log10((b[1] - b[0]) / 4)));
    if ((b[1] - b[0]) / step > 20) step *= (b[1] - b[0]) / step > 40 ? 5 : 2;
    for (var gx = Math.ceil(b[0] / step) * step; gx <= b[1]; gx += step)
      grid.appendChild(sv("line", { x1: X(gx), x2: X(gx), y1: 0, y2: MS, stroke: "#eee" }));
    for (var gy = Math.ceil(b[2] / step) * step; gy <= b[3]; gy += step)
      grid.appendChild(sv("line", { x1: 0, x2: MS, y1: Y(gy), y2: Y(gy), stroke: "#eee" }));
    grid.appendChild(sv("text", { x: 6, y: MS - 6, "font-size": 11, fill: "#777" }, "grid " + fmt(step) + " m"));
    map.appendChild(grid);
    var robot = null;
    scene.entities.forEach(function (e) { if (e.kind === "robot") robot = e; });
    var links = sv("g", { "class": "links" });
    map.appendChild(links);
    var seen = {};
    scene.entities.forEach(function (e) {
      var g = sv("g", { "data-entity": e.entity, "data-kind": e.kind });
      g.appendChild(sv("title", {}, e.label + (e.distance !== undefined ? " (" + fmt(e.distance) + " m)" : "")));
      var x = X(e.x), y = Y(e.y);
      if (e.kind === "zone") {
        var r = e.radius * s;
        if (e.start === undefined) {
          g.appendChild(sv("circle", { cx: x, cy: y, r: r, fill: "none", stroke: e.colour, "stroke-width": 2, "stroke-dasharray": "6 4" }));
        } else {
          var a0 = e.start * Math.PI / 180, a1 = e.end * Math.PI / 180;
          var large = ((e.end - e.start) % 360 + 360) % 360 > 180 ? 1 : 0;
          var d = "M" + x + " " + y + " L" + (x + r * Math.cos(a0)) + " " + (y - r * Math.sin(a0)) +
            " A" + r + " " + r + " 0 " + large + " 0 " + (x + r * Math.cos(a1)) + " " + (y - r * Math.sin(a1)) + " Z";
          if (Math.abs(e.end - e.start) >= 360) d = null;
          g.appendChild(d ? sv("path", { d: d, fill: e.colour, "fill-opacity": 0.25, stroke: e.colour })
                          : sv("circle", { cx: x, cy: y, r: r, fill: e.colour, "fill-opacity": 0.25 }));
        }
      } else if (e.kind === "robot") {
        var h = scene.heading * Math.PI / 180;
        g.appendChild(sv("line", { x1: x, y1: y, x2: x + 26 * Math.cos(h), y2: y - 26 * Math.sin(h), stroke: e.colour, "stroke-width": 3 }));
        g.appendChild(sv("rect", { x: x - 8, y: y - 8, width: 16, height: 16, fill: e.colour, "class": "marker" }));
        g.appendChild(label(x, y + 18, e.label));
      } else if (e.kind === "occluder") {
        g.appendChild(sv("rect", { x: x - 9, y: y - 9, width: 18, height: 18, fill: e.colour, "class": "marker",
          transform: "rotate(45 " + x + " " + y + ")" }));
        g.appendChild(label(x, y + 4, e.label));
      } else if (e.kind === "point" || e.kind === "member") {
        if (robot) links.appendChild(sv("line", { x1: X(robot.x), y1: Y(robot.y), x2: x, y2: y, stroke: "#999" }));
        if (robot) links.appendChild(sv("text", { x: (X(robot.x) + x) / 2 + 4, y: (Y(robot.y) + y) / 2 - 4, "font-size": 11, fill: "#555" }, fmt(e.distance) + " m"));
        g.appendChild(sv("circle", { cx: x, cy: y, r: e.kind === "point" ? 9 : 8, fill: e.colour, "class": "marker" }));
        g.appendChild(label(x, y + 4, e.label));
      } else {
        g.appendChild(sv("line", { x1: X(e.from_x), y1: Y(e.from_y), x2: x, y2: y, stroke: e.colour, "stroke-width": 2, "stroke-dasharray": "5 3" }));
        g.appendChild(sv("circle", { cx: x, cy: y, r: 9, fill: "none", stroke: e.colour, "stroke-width": 3, "class": "marker" }));
        g.appendChild(label(x, y - 8, e.label, { fill: e.colour }));
      }
      map.appendChild(g);
      var key = e.kind === "member" ? e.collection : e.kind === "zone" || e.kind === "point" ? e.label : e.kind;
      if (!seen[key]) {
        seen[key] = true;
        var li = el("li");
        var sw = el("span", { "class": "swatch" });
        sw.style.background = e.colour;
        li.appendChild(sw);
        li.appendChild(document.createTextNode(e.kind === "member" ? e.collection : e.kind === "zone" ? e.label + " (" + fmt(e.radius) + " m)" : e.kind === "point" || e.kind === "robot" ? e.label : e.kind));
        legend.appendChild(li);
      }
    });
  }

  /* ---- one tick: why, why-not, map ------------------------------------------------ */
  var why = document.getElementById("why");
  function showTick(d) {
    clear(why);
    why.setAttribute("data-t", String(d.t));
    why.setAttribute("data-behaviour", d.behaviour);
    why.setAttribute("data-binding", d.why.binding.join(" "));
    why.appendChild(el("p", { "class": "decision" }, "t = " + fmt(d.t) + " s: " + d.behaviour +
      (d.request ? " (requested " + d.request + ")" : "")));
    if (d.static_note) why.appendChild(el("p", { "class": "hint" }, d.static_note));
    why.appendChild(el("p", { "class": "why-text" }, d.why.text));
    if (d.why.binding.length) {
      var p = el("p", {}, "Binding: ");
      d.why.binding.forEach(function (c, i) {
        if (i) p.appendChild(document.createTextNode(", "));
        p.appendChild(el("span", { "class": "binding", "data-constraint": c }, c));
        p.appendChild(document.createTextNode(" (margin " + fmt(d.why.margins[c], 3) + ")"));
      });
      why.appendChild(p);
    }
    if (d.why.sufficient_reason) {
      var facts = Object.keys(d.why.sufficient_reason).map(function (k) { return k + " = " + fmt(d.why.sufficient_reason[k], 3); });
      why.appendChild(el("p", {}, "Sufficient reason: " + (facts.length ? facts.join(", ") : "(none: always)")));
    }
    (d.notes || []).forEach(function (n) { why.appendChild(el("p", { "class": "hint" }, "Note: " + n)); });
    if (d.why_not.length) {
      why.appendChild(el("h3", {}, "Why not …"));
      var ul = el("ul", { "class": "why-not" });
      d.why_not.forEach(function (w) {
        ul.appendChild(el("li", { "data-behaviour": w.behaviour, "class": w.permitted ? "permitted" : "" }, w.text));
      });
      why.appendChild(ul);
    }
    drawMap(d.scene);
  }

  function markSelected(i, t) {
    Array.prototype.forEach.call(timeline.querySelectorAll("button"), function (b) {
      b.setAttribute("aria-pressed", b.getAttribute("data-index") === String(i) ? "true" : "false");
    });
    cursor.setAttribute("x1", xOf(t)); cursor.setAttribute("x2", xOf(t));
    cursor.setAttribute("visibility", "visible");
    document.getElementById("at").value = String(t);
  }

  function select(t, i) {
    state.t = t; state.stretch = i;
    markSelected(i, t);
    var seq = ++state.tickSeq;
    if (STATIC) {
      var d = DATA.ticks[String(i)];
      if (!d) { clear(why); why.appendChild(el("p", { "class": "hint" }, "This static page holds no explanation for that stretch.")); return; }
      if (Math.abs(t - d.t) > 1e-9) d = Object.assign({}, d, { static_note: "A static page holds each stretch's first tick: shown is t = " + fmt(d.t) + " s." });
      showTick(d);
      return;
    }
    why.setAttribute("aria-busy", "true");
    fetch("api/tick?t=" + encodeURIComponent(t)).then(function (r) { return r.json(); }).then(function (d) {
      if (seq !== state.tickSeq) return;
      why.removeAttribute("aria-busy");
      if (d.error) { clear(why); why.appendChild(el("p", { "class": "hint" }, d.error.message)); return; }
      showTick(d);
    }).catch(function (e) {
      if (seq !== state.tickSeq) return;
      why.removeAttribute("aria-busy");
      clear(why);
      why.appendChild(el("p", { "class": "hint" }, "The server did not answer (" + e + "): is certexplain view still running?"));
    });
  }

  /* ---- ask ----------------------------------------------------------------------- */
  var form = document.getElementById("ask-form");
  if (form && !STATIC) {
    var key = null;
    try { key = sessionStorage.getItem("certexplain-session"); } catch (e) { key = null; }
    if (!key) {
      key = "tab-" + Date.now().toString(36) + "-" + Math.random().toString(36).slice(2, 10);
      try { sessionStorage.setItem("certexplain-session", key); } catch (e) { /* memory for this load only */ }
    }
    var answers = document.getElementById("answers");
    var input = document.getElementById("ask");
    form.addEventListener("submit", function (ev) {
      ev.preventDefault();
      var q = input.value;
      if (!q.trim()) return;
      input.value = "";
      var li = el("li", { "class": "turn", "aria-busy": "true" });
      li.appendChild(el("p", { "class": "question" }, q));
      var ans = el("p", { "class": "answer" }, "…");
      li.appendChild(ans);
      answers.appendChild(li);
      var body = { session: key, question: q, role: document.getElementById("role").value };
      if (state.t !== null) body.t = state.t;
      fetch("api/ask", { method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body) })
        .then(function (r) { return r.json(); })
        .then(function (a) {
          li.removeAttribute("aria-busy");
          if (a.error) { li.className = "turn error"; ans.textContent = a.error.message; return; }
          ans.textContent = a.answer;
          li.setAttribute("data-intent", a.intent);
          li.setAttribute("data-t", String(a.t));
          li.appendChild(el("p", { "class": "meta" }, a.intent + " at t = " + fmt(a.t) + " s (" + a.behaviour + ")"));
          if (typeof a.t === "number" && a.t !== state.t) {
            if (a.scene) { state.t = a.t; state.stretch = stretchAt(a.t); markSelected(state.stretch, a.t); }
            else select(a.t, stretchAt(a.t));
          }
          if (a.scene) drawMap(a.scene);
          li.scrollIntoView({ block: "nearest" });
        })
        .catch(function (e) { li.className = "turn error"; ans.textContent = String(e); });
    });
  }

  if (O.stretches.length) {
    var last = O.stretches.length - 1;
    select(O.stretches[last].t_start, last);
  }
})();
