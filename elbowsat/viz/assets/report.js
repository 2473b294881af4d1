// elbowsat report page: the meshcat replay and the run's plots (uPlot) on one time cursor.
// Time t is run time in s. The meshcat clip plays key k at k / (fps * speed) s, so clip time = t / speed.
// Open the page as page.html#t=2.5 to hold it at t = 2.5 s.

// Tick labels that keep their meaning at any scale: as many digits as the step between ticks needs,
// in exponent form below 1e-3 and from 1e5 (uPlot's own labels read "0" at every tick of a 1e-5 rad axis).
function elbowsatTickLabels(splits) {
  var finite = splits.filter(function (v) { return v != null && isFinite(v); });
  if (!finite.length) { return splits.map(function () { return ""; }); }
  var step = finite.length > 1 ? Math.abs(finite[1] - finite[0]) : Math.abs(finite[0]);
  var big = Math.max.apply(null, finite.map(Math.abs));
  if (!(step > 0)) { step = big || 1; }
  var scale = Math.floor(Math.log10(step) + 1e-9);
  var mantissa = step / Math.pow(10, scale);  // 1, 2, 2.5 or 5 with uPlot's steps: 2.5 needs one digit more
  var extra = Math.abs(mantissa - Math.round(mantissa)) > 1e-6 ? 1 : 0;
  if (big !== 0 && (big < 1e-3 || big >= 1e5)) {
    var digits = Math.max(0, Math.min(6, Math.floor(Math.log10(big) + 1e-9) - scale + extra));
    return splits.map(function (v) {
      if (v == null || !isFinite(v)) { return ""; }
      return v === 0 ? "0" : v.toExponential(digits).replace("e-", "e−");
    });
  }
  var decimals = Math.max(0, Math.min(12, extra - scale));
  return splits.map(function (v) { return v == null || !isFinite(v) ? "" : v.toFixed(decimals).replace(/^-/, "−"); });
}

(function () {
  "use strict";
  var state = { t: 0, playing: false, ready: false, end: 0, speed: 1, loop: false, joint: 0 };
  var charts = [];
  var viewerEl = document.getElementById("viewer");
  var statusEl = document.getElementById("status");
  var scrub = document.getElementById("scrub");
  var clock = document.getElementById("clock");
  var playButton = document.getElementById("play");
  var viewer = new MeshCat.Viewer(viewerEl);
  window.viewer = viewer;

  function fail(message) {
    statusEl.textContent = message;
    statusEl.className = "error";
    document.body.dataset.error = message;
  }

  async function inflate() {
    // No fetch(): a data: URL is a network load to the browser (and to headless virtual time).
    var binary = atob(document.getElementById("elbowsat-payload").textContent.trim());
    var packed = new Uint8Array(binary.length);
    for (var i = 0; i < binary.length; i++) { packed[i] = binary.charCodeAt(i); }
    var stream = new Blob([packed]).stream().pipeThrough(new DecompressionStream("gzip"));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }

  function join(buffer, segments) {
    if (segments.length === 1) { return buffer.slice(segments[0][0], segments[0][0] + segments[0][1]); }
    var size = 0, offset = 0, i;
    for (i = 0; i < segments.length; i++) { size += segments[i][1]; }
    var out = new Uint8Array(size);
    for (i = 0; i < segments.length; i++) {
      out.set(buffer.subarray(segments[i][0], segments[i][0] + segments[i][1]), offset);
      offset += segments[i][1];
    }
    return out;
  }

  function nearest(x, t) {
    var lo = 0, hi = x.length - 1;
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (x[mid] < t) { lo = mid; } else { hi = mid; } }
    return Math.abs(x[hi] - t) < Math.abs(x[lo] - t) ? hi : lo;
  }

  // --- time --------------------------------------------------------------------------------------
  function place(chart) {  // the time cursor of one chart, at state.t
    var left = chart.plot.valToPos(state.t, "x");
    if (!isFinite(left)) { return; }  // the chart has not been laid out yet: its draw hook places it
    chart.cursor.style.left = left + "px";
    chart.cursor.dataset.left = left.toFixed(2);
    chart.cursor.dataset.time = state.t.toFixed(4);
  }

  function show(t) {
    state.t = t;
    scrub.value = String(t);
    clock.textContent = "t = " + t.toFixed(3) + " s";
    document.body.dataset.time = t.toFixed(4);
    charts.forEach(function (chart) {
      place(chart);
      try { chart.plot.setLegend({ idx: nearest(chart.x, t) }); } catch (e) { /* legend hidden */ }
    });
  }

  function setTime(t) {
    t = Math.max(0, Math.min(state.end, t));
    var animator = viewer.animator;
    if (animator.playing) { animator.pause(); }
    animator.seek(t / state.speed);
    show(t);
  }

  function setPlaying(playing) {
    if (playing && state.t >= state.end && !state.loop) { setTime(0); }
    state.playing = playing;
    playButton.innerHTML = playing ? "&#10074;&#10074;" : "&#9654;";
    document.body.dataset.playing = playing ? "1" : "0";
  }

  var last = null;
  function frame(now) {
    if (state.ready) {
      if (viewer.animator.playing) {  // played from meshcat's own controls: follow it
        var clip = viewer.animator.actions.reduce(function (a, action) { return Math.max(a, action.time); }, 0);
        show(Math.min(state.end, clip * state.speed));
      } else if (state.playing) {
        if (last !== null) {
          var t = state.t + (now - last) / 1000 * state.speed;
          if (t >= state.end) {
            if (state.loop && state.end > 0) { t = t % state.end; } else { t = state.end; setPlaying(false); }
          }
          setTime(t);
        }
        last = now;
      }
      if (!state.playing) { last = null; }
    }
    window.requestAnimationFrame(frame);
  }

  function hashTime() {
    var match = /(?:^#|&)t=([-+0-9.eE]+)/.exec(window.location.hash);
    return match ? parseFloat(match[1]) : null;
  }

  // --- plots -------------------------------------------------------------------------------------
  function visible(series) { return series.joint === undefined || series.joint === state.joint; }

  function drawLines(lines) {
    return function (u) {
      var ctx = u.ctx, ratio = window.devicePixelRatio || 1;
      ctx.save();
      ctx.strokeStyle = "#b00020";
      ctx.fillStyle = "#b00020";
      ctx.lineWidth = 1.5 * ratio;
      ctx.setLineDash([5 * ratio, 3 * ratio]);
      ctx.font = (11 * ratio) + "px sans-serif";
      lines.forEach(function (line) {
        var y = u.valToPos(line.y, "y", true);
        ctx.beginPath();
        ctx.moveTo(u.bbox.left, y);
        ctx.lineTo(u.bbox.left + u.bbox.width, y);
        ctx.stroke();
        ctx.fillText(line.label, u.bbox.left + 4 * ratio, y + (line.y > 0 ? 12 : -4) * ratio);
      });
      ctx.restore();
    };
  }

  function legendRows(chart) {
    var rows = chart.plot.root.querySelectorAll(".u-legend .u-series");
    chart.spec.series.forEach(function (series, i) {
      if (rows[i + 1]) { rows[i + 1].style.display = visible(series) ? "" : "none"; }
    });
  }

  function makeChart(spec, x, width) {
    var figure = document.createElement("figure");
    figure.className = "chart";
    figure.dataset.id = spec.id;
    var caption = document.createElement("figcaption");
    caption.textContent = spec.title + (spec.unit ? " [" + spec.unit + "]" : "");
    figure.appendChild(caption);
    document.getElementById("charts").appendChild(figure);
    var shown = spec.series.filter(visible).length;
    if (shown > 16) {
      var note = document.createElement("span");
      note.className = "note";
      note.textContent = " (" + shown + " curves; legend hidden)";
      caption.appendChild(note);
    }
    var series = [{ label: "t [s]", value: function (u, v) { return v == null ? "–" : v.toFixed(3); } }];
    spec.series.forEach(function (s) {
      series.push({
        label: s.label,
        stroke: s.color,
        width: s.dash ? 1 : 1.5,
        dash: s.dash || undefined,
        show: visible(s),
        value: function (u, v) {
          if (v == null) { return "–"; }
          return s.scale ? (v * s.scale).toPrecision(4) + " N·m" : v.toPrecision(4);
        },
      });
    });
    var range = spec.range;
    var chart = null;
    var plot = new uPlot({
      width: width,
      height: 190,
      series: series,
      scales: { x: { time: false }, y: range ? { range: function () { return range; } } : {} },
      axes: [  // the same plot width everywhere; y tick labels that read right at any scale
        { size: 36 },
        { size: 56, label: spec.unit || " ", labelSize: 14, values: function (u, splits) { return elbowsatTickLabels(splits); } },
      ],
      cursor: { drag: { x: false, y: false, setScale: false }, points: { show: false } },
      legend: { show: shown <= 16, live: true },
      hooks: { draw: (spec.lines.length ? [drawLines(spec.lines)] : []).concat([function () { if (chart) { place(chart); } }]) },
    }, [x].concat(spec.series.map(function (s) { return s.data; })), figure);
    var cursor = document.createElement("div");
    cursor.className = "time-cursor";
    plot.over.appendChild(cursor);
    chart = { spec: spec, plot: plot, x: x, cursor: cursor };
    var dragging = false;
    function seek(event) {
      var box = plot.over.getBoundingClientRect();
      setPlaying(false);
      setTime(plot.posToVal(event.clientX - box.left, "x"));
    }
    plot.over.addEventListener("pointerdown", function (e) { dragging = true; plot.over.setPointerCapture(e.pointerId); seek(e); });
    plot.over.addEventListener("pointermove", function (e) { if (dragging) { seek(e); } });
    plot.over.addEventListener("pointerup", function () { dragging = false; });
    plot.over.addEventListener("mouseleave", function () { show(state.t); });
    legendRows(chart);
    return chart;
  }

  function chooseJoint(j) {
    state.joint = j;
    charts.forEach(function (chart) {
      chart.spec.series.forEach(function (s, i) {
        if (s.joint !== undefined) { chart.plot.setSeries(i + 1, { show: visible(s) }); }
      });
      legendRows(chart);
    });
    show(state.t);
  }

  function chartWidth() { return Math.max(320, document.getElementById("charts").clientWidth - 4); }

  function resize() {
    viewer.set_3d_pane_size(viewerEl.clientWidth, viewerEl.clientHeight);
    var width = chartWidth();
    charts.forEach(function (chart) { chart.plot.setSize({ width: width, height: 190 }); });
    show(state.t);
  }

  // --- start -------------------------------------------------------------------------------------
  async function start() {
    var manifest = JSON.parse(document.getElementById("elbowsat-manifest").textContent);
    var buffer = await inflate();
    var failed = 0;
    manifest.commands.forEach(function (segments) {  // in drawing order: meshes before the animation
      try { viewer.handle_command_bytearray(join(buffer, segments)); } catch (e) { failed += 1; console.error(e); }
    });
    var report = JSON.parse(new TextDecoder().decode(buffer.subarray(manifest.report[0], manifest.report[0] + manifest.report[1])));
    state.end = report.end;
    state.speed = report.speed;
    state.loop = report.loop;
    scrub.max = String(report.end);
    if (report.joints) {
      var select = document.getElementById("joint");
      report.joints.forEach(function (name, j) {
        var option = document.createElement("option");
        option.value = String(j);
        option.textContent = (j + 1) + ": " + name;
        select.appendChild(option);
      });
      select.addEventListener("change", function () { chooseJoint(parseInt(select.value, 10)); });
      document.getElementById("joint-choice").hidden = false;
    }
    var width = chartWidth();
    report.charts.forEach(function (spec) { charts.push(makeChart(spec, report.x, width)); });
    viewer.animator.pause();
    window.addEventListener("resize", resize);
    resize();
    var held = hashTime();
    setTime(held === null ? 0 : held);
    state.ready = true;
    setPlaying(held === null);
    statusEl.textContent = report.runs.length + (report.runs.length === 1 ? " run" : " runs") + ", " +
      report.end.toFixed(2) + " s; click or drag a plot, or the slider, to move the cursor" +
      (failed ? "; " + failed + " drawing commands failed (see the console)" : "");
    document.body.dataset.ready = "1";
  }

  scrub.addEventListener("input", function () { setPlaying(false); setTime(parseFloat(scrub.value)); });
  playButton.addEventListener("click", function () { setPlaying(!state.playing); });
  document.addEventListener("keydown", function (e) {
    if (e.code === "Space" && e.target.tagName !== "INPUT" && e.target.tagName !== "SELECT") { e.preventDefault(); setPlaying(!state.playing); }
  });
  window.addEventListener("hashchange", function () {
    var held = hashTime();
    if (held !== null && state.ready) { setPlaying(false); setTime(held); }
  });
  window.elbowsat = { state: state, setTime: setTime, play: function () { setPlaying(true); }, pause: function () { setPlaying(false); } };
  window.requestAnimationFrame(frame);
  start().catch(function (e) { fail("cannot load the replay: " + e); console.error(e); });
})();
