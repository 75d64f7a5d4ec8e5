"""The interactive view of a run: one self-contained HTML page, and its live form.

The page (plotly, its script inlined, so that it opens with no network) has the 3D scene on
the left and two plots on the right that share its time:

* **scene**: the way-points, the reference path, the vehicle's path, and the vehicle
  itself, drawn as its body axes (x forward in red, y starboard in green, z down in blue)
  at its position, with the reference's point at the same instant.  East is to the right,
  north away, depth down (the NED frame seen from above the sea).
* **tracking error**: the position error eta - eta_d in north, east and down [m].
* **control input**: each thruster's thrust [N] for a vehicle with thrusters, the
  generalized force tau otherwise (X, Y, Z [N], K, M, N [N m]).

A time slider (and Play) moves the vehicle along its run, and a cursor on both plots.
:func:`view_html` makes the page of a recorded run (``auvtrack view``); :func:`live_html`
the page of ``auvtrack serve --web``, whose vehicle and plots are fed over a WebSocket
(:data:`LIVE_SCRIPT`).  Both draw one figure layout (:func:`_figure`), so the trace order of
:data:`TRACES` holds for both.
"""

from __future__ import annotations

import json
import math

import numpy as np

from auvtrack.optional import require

__all__ = ["TRACES", "FRAMES_MAX", "view_html", "live_html", "body_axes", "view_frames", "VIEW_SCRIPT", "LIVE_SCRIPT",
           "value_span", "finite_or_none"]

#: the traces of the page, in order (the live script and the tests index them so)
TRACES = ("waypoints", "reference", "path", "vehicle", "reference_point", "error_n", "error_e", "error_d",
          "error_cursor", "input_cursor")
#: a view has at most this many slider frames (samples evenly spaced over the run)
FRAMES_MAX = 200
#: the control plot's traces and title without thrusters, and its title with
TAU_NAMES = ("X", "Y", "Z", "K", "M", "N")
TAU_TITLE = "control input tau [N, N m]"
THRUST_TITLE = "thrust of each thruster [N]"
_AXIS_COLOURS = ("#d62728", "#2ca02c", "#1f77b4")


def _go():
    return require("plotly.graph_objects", "view", "the HTML view")


def _subplots():
    return require("plotly.subplots", "view", "the HTML view")


def display(points: np.ndarray) -> tuple[list, list, list]:
    """Scene coordinates of NED points (rows n, e, d): x = east, y = north, z = depth."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    return p[:, 1].tolist(), p[:, 0].tolist(), p[:, 2].tolist()


def body_axes(eta, length: float) -> dict:
    """The vehicle as its body axes at eta: scene coordinates of three segments from its position,
    ``length`` along x, ``length / 2`` along y and z, separated by None, with a colour per vertex."""
    from auvtrack.model.kinematics import rotation_matrix

    eta = np.asarray(eta, dtype=float)
    p = eta[:3]
    R = rotation_matrix(*eta[3:])
    xs, ys, zs, colours = [], [], [], []
    for axis, scale, colour in zip(range(3), (1.0, 0.5, 0.5), _AXIS_COLOURS):
        tip = p + scale * length * R[:, axis]
        for q in (p, tip):
            xs.append(float(q[1]))
            ys.append(float(q[0]))
            zs.append(float(q[2]))
            colours.append(colour)
        xs.append(None)
        ys.append(None)
        zs.append(None)
        colours.append(colour)
    return dict(x=xs, y=ys, z=zs, line_color=colours)


def axis_length(points) -> float:
    """The body axes' length: 6 % of the mission's extent, at least 0.5 m."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    extent = float(np.ptp(p, axis=0).max()) if len(p) else 0.0
    return max(0.5, 0.06 * extent)


def scene_box(points) -> dict:
    """The scene's axes for NED ``points``: ranges padded by 5 % (at least 1 m), east and north to scale, depth
    to scale too unless the points are nearly level, when its box is drawn 0.3 of the horizontal size (a flat
    mission would be a line seen edge on).  Depth grows downwards."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    p = p[np.all(np.isfinite(p), axis=1)]
    if not len(p):
        p = np.zeros((1, 3))
    lo, hi = p.min(axis=0), p.max(axis=0)
    pad = np.maximum(0.05 * (hi - lo), 1.0)
    lo, hi = lo - pad, hi + pad
    north, east, down = hi - lo
    size = max(north, east)
    return dict(xaxis=dict(title="east [m]", range=[float(lo[1]), float(hi[1])], autorange=False),
                yaxis=dict(title="north [m]", range=[float(lo[0]), float(hi[0])], autorange=False),
                zaxis=dict(title="depth [m]", range=[float(hi[2]), float(lo[2])], autorange=False),
                aspectmode="manual", aspectratio=dict(x=east / size, y=north / size, z=max(down / size, 0.3)))


def _figure(*, waypoints, reference, path, t, error, inputs, input_names, input_title, eta0, eta_d0, length,
            title):
    go, sp = _go(), _subplots()
    fig = sp.make_subplots(rows=2, cols=2, column_widths=[0.58, 0.42], horizontal_spacing=0.06,
                           vertical_spacing=0.12, shared_xaxes=True,
                           specs=[[{"type": "scene", "rowspan": 2}, {"type": "xy"}], [None, {"type": "xy"}]],
                           subplot_titles=("", "tracking error eta - eta_d [m]", input_title))
    wx, wy, wz = display(waypoints)
    fig.add_trace(go.Scatter3d(x=wx, y=wy, z=wz, mode="markers+text", name="way-points",
                               text=[str(i) for i in range(len(wx))], textposition="top center", textfont=dict(size=13),
                               marker=dict(size=4, color="black", symbol="diamond")), row=1, col=1)
    rx, ry, rz = display(reference)
    fig.add_trace(go.Scatter3d(x=rx, y=ry, z=rz, mode="lines", name="reference",
                               line=dict(color="#ff7f0e", width=3, dash="dash")), row=1, col=1)
    px, py, pz = display(path)
    fig.add_trace(go.Scatter3d(x=px, y=py, z=pz, mode="lines", name="vehicle path",
                               line=dict(color="#1f77b4", width=4)), row=1, col=1)
    axes = body_axes(eta0, length)
    fig.add_trace(go.Scatter3d(x=axes["x"], y=axes["y"], z=axes["z"], mode="lines", name="vehicle",
                               line=dict(color=axes["line_color"], width=8)), row=1, col=1)
    qx, qy, qz = display(eta_d0[:3])
    fig.add_trace(go.Scatter3d(x=qx, y=qy, z=qz, mode="markers", name="reference now",
                               marker=dict(size=5, color="#ff7f0e")), row=1, col=1)
    for j, (name, colour) in enumerate(zip(("north", "east", "down"), _AXIS_COLOURS)):
        fig.add_trace(go.Scatter(x=list(t), y=error[:, j].tolist() if len(error) else [], mode="lines",
                                 name=name, line=dict(color=colour, width=1.5), legend="legend2"),
                      row=1, col=2)
    cursor = dict(mode="lines", line=dict(color="grey", width=1), showlegend=False, hoverinfo="skip")
    t0 = float(t[0]) if len(t) else 0.0
    fig.add_trace(go.Scatter(x=[t0, t0], y=value_span(error), name="now", **cursor), row=1, col=2)
    fig.add_trace(go.Scatter(x=[t0, t0], y=value_span(inputs), name="now", **cursor), row=2, col=2)
    t_in = list(t[:len(inputs)])
    for j, name in enumerate(input_names):
        fig.add_trace(go.Scatter(x=t_in, y=inputs[:, j].tolist() if len(inputs) else [], mode="lines", name=name,
                                 line=dict(width=1.2), legend="legend3"), row=2, col=2)
    fig.update_xaxes(title_text="t [s]", row=2, col=2)
    fig.update_layout(
        title=dict(text=title, x=0.01), height=760, margin=dict(l=10, r=190, t=50, b=10),
        legend=dict(orientation="h", x=0.0, y=0.0, yanchor="bottom", bgcolor="rgba(255,255,255,0.7)"),
        legend2=dict(x=1.01, xanchor="left", y=1.0, yanchor="top", font=dict(size=10)),
        legend3=dict(x=1.01, xanchor="left", y=0.44, yanchor="top", font=dict(size=10)),
        uirevision="view", scene=scene_box(np.vstack([np.reshape(waypoints, (-1, 3)), np.reshape(path, (-1, 3)),
                                                      np.reshape(reference, (-1, 3))])))
    return fig


def value_span(values) -> list[float]:
    """The cursor's ends: the finite range of ``values`` (None, NaN and inf left out), or [-1, 1] for none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not len(v):
        return [-1.0, 1.0]
    lo, hi = float(v.min()), float(v.max())
    return [lo, hi] if hi > lo else [lo - 1.0, hi + 1.0]


def _inputs(result) -> tuple[np.ndarray, list[str]]:
    thrust = np.asarray(result.thrust, dtype=float)
    if thrust.ndim == 2 and thrust.shape[1] > 0 and len(thrust):
        names = list(result.thruster_names) or [f"T{i + 1}" for i in range(thrust.shape[1])]
        return thrust, names, THRUST_TITLE
    return np.asarray(result.tau, dtype=float), list(TAU_NAMES), TAU_TITLE


def view_frames(n_samples: int, frames_max: int = FRAMES_MAX) -> np.ndarray:
    """The sample indices of the slider's frames: at most ``frames_max``, evenly spaced, first and last included."""
    if n_samples <= 0:
        return np.zeros(0, dtype=int)
    count = min(int(frames_max), n_samples)
    return np.unique(np.round(np.linspace(0, n_samples - 1, count)).astype(int))


def view_html(result, waypoints, *, title: str = "auvtrack run", frames_max: int = FRAMES_MAX) -> str:
    """The self-contained HTML page of a recorded run (a :class:`~auvtrack.sim.engine.SimulationResult`).

    ``waypoints`` is the mission's (m, >= 3) array (north, east, down, ...).  Samples that are not
    finite (a run that diverged) are left out of the lines and the frames; the page's title says so.
    """
    t = np.asarray(result.t, dtype=float)
    eta, eta_d = np.asarray(result.eta, dtype=float), np.asarray(result.eta_d, dtype=float)
    sound = np.all(np.isfinite(eta), axis=1) & np.all(np.isfinite(eta_d), axis=1)
    n_sound = int(np.argmin(sound)) if not sound.all() else len(t)
    if n_sound == 0:
        raise ValueError("the run has no finite sample to draw")
    if n_sound < len(t):
        title = f"{title}: diverged at t = {t[n_sound]:.1f} s (drawn until then)"
    t, eta, eta_d = t[:n_sound], eta[:n_sound], eta_d[:n_sound]
    error = np.asarray(result.error, dtype=float)[:n_sound, :3]
    inputs, names, input_title = _inputs(result)
    inputs = inputs[:max(0, n_sound - 1)]
    w = np.atleast_2d(np.asarray(waypoints, dtype=float))
    length = axis_length(np.vstack([w[:, :3], eta[:, :3]]))
    fig = _figure(waypoints=w[:, :3], reference=eta_d[:, :3], path=eta[:, :3], t=t, error=error, inputs=inputs,
                  input_names=names, input_title=input_title, eta0=eta[0], eta_d0=eta_d[0], length=length, title=title)
    idx = view_frames(len(t), frames_max)
    span_e, span_u = value_span(error), value_span(inputs)
    frames = []
    for k in idx:
        axes = body_axes(eta[k], length)
        frames.append(dict(sample=int(k), t=float(t[k]), vehicle=axes, reference_now=list(display(eta_d[k, :3]))))
    steps = [dict(method="skip", label=f"{t[k]:.0f} s", value=str(i)) for i, k in enumerate(idx)]
    fig.update_layout(
        sliders=[dict(active=0, steps=steps, x=0.06, len=0.92, y=0.0, yanchor="top", pad=dict(t=30),
                      currentvalue=dict(prefix="t = "))],
        updatemenus=[dict(type="buttons", direction="left", x=0.0, y=0.0, yanchor="top", pad=dict(t=30, r=10),
                          showactive=False, buttons=[dict(label="Play", method="skip", args=[]),
                                                     dict(label="Pause", method="skip", args=[])])],
        margin=dict(b=110))
    script = VIEW_SCRIPT % {"traces": json.dumps(list(TRACES)), "frames": json.dumps(frames),
                            "spans": json.dumps([span_e, span_u])}
    return fig.to_html(include_plotlyjs=True, full_html=True, div_id="view", config={"responsive": True},
                       post_script=script)


#: both pages' drawing: one Plotly.restyle for every trace that changes (one render; a restyle per trace
#: would render the WebGL scene once for each).  An attribute a trace does not change is undefined in its
#: place, which restyle skips.
_APPLY = """
  function apply(gd, changes, layout) {
    var indices = Object.keys(changes).map(Number), update = {};
    indices.forEach(function (index, n) {
      Object.keys(changes[index]).forEach(function (key) {
        if (!update[key]) { update[key] = new Array(indices.length); }
        update[key][n] = changes[index][key];
      });
    });
    return layout ? Plotly.update(gd, update, layout, indices) : Plotly.restyle(gd, update, indices);
  }
"""

#: the recorded view's script: the slider's steps and Play redraw the moving traces (no plotly frames: an
#: interrupted plotly animation rejects its promise, an error in the page's console)
VIEW_SCRIPT = """
(function () {
  var gd = document.getElementById("view");
  var T = %(traces)s, ix = function (n) { return T.indexOf(n); };
  var F = %(frames)s, spans = %(spans)s, timer = null, shown = 0;
""" + _APPLY + """
  function show(i) {
    var f = F[i], changes = {};
    shown = i;
    changes[ix("vehicle")] = {x: f.vehicle.x, y: f.vehicle.y, z: f.vehicle.z, "line.color": f.vehicle.line_color};
    changes[ix("reference_point")] = {x: f.reference_now[0], y: f.reference_now[1], z: f.reference_now[2]};
    changes[ix("error_cursor")] = {x: [f.t, f.t], y: spans[0]};
    changes[ix("input_cursor")] = {x: [f.t, f.t], y: spans[1]};
    return apply(gd, changes).then(function () {
      gd.dataset.frame = String(i);
      gd.dataset.sample = String(f.sample);
    });
  }
  function stop() { if (timer !== null) { clearInterval(timer); timer = null; } }
  gd.on("plotly_sliderchange", function (e) { stop(); show(Number(e.step.value)); });
  gd.on("plotly_buttonclicked", function (e) {
    stop();
    if (e.button.label !== "Play") { return; }
    var i = shown >= F.length - 1 ? 0 : shown + 1, busy = false;
    timer = setInterval(function () {
      if (busy) { return; }
      busy = true;
      gd.layout.sliders[0].active = i;
      show(i).then(function () { busy = false; });
      i += 1;
      if (i >= F.length) { stop(); }
    }, 80);
  });
  show(0);
})();
"""


#: the live page's script: it reads the vehicle's messages from the page's WebSocket (/ws), appends their
#: new points to its copy of the history, and draws the newest state (a message that arrives while one is
#: drawn waits, and its points join the next drawing)
LIVE_SCRIPT = """
(function () {
  var gd = document.getElementById("view");
  var T = %(traces)s, ix = function (n) { return T.indexOf(n); };
  var status = document.getElementById("live-status"), busy = false, latest = null, last = 0;
  var H = null;
""" + _APPLY + """
  function fresh(n_in) {
    var h = {path: {x: [], y: [], z: []}, reference: {x: [], y: [], z: []}, t: [], error: [[], [], []], input: []};
    for (var j = 0; j < n_in; j++) { h.input.push([]); }
    return h;
  }
  function push(into, values, limit) {
    Array.prototype.push.apply(into, values);
    if (into.length > limit) { into.splice(0, into.length - limit); }
  }
  function take(s) {
    if (s.full || H === null) { H = fresh(s.input.length); }
    ["x", "y", "z"].forEach(function (k) {
      push(H.path[k], s.path[k], s.limits.path);
      push(H.reference[k], s.reference[k], s.limits.path);
    });
    push(H.t, s.t, s.limits.plots);
    s.error.forEach(function (values, j) { push(H.error[j], values, s.limits.plots); });
    s.input.forEach(function (values, j) { push(H.input[j], values, s.limits.plots); });
    latest = s;
  }
  function connect() {
    var ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
    ws.onopen = function () { status.textContent = "live"; };
    ws.onclose = function () { status.textContent = "disconnected: retrying"; setTimeout(connect, 1000); };
    ws.onmessage = function (event) { take(JSON.parse(event.data)); schedule(); };
  }
  function schedule() {              // one drawing at a time, at most every 100 ms: the page stays responsive
    if (busy || latest === null) { return; }
    busy = true;
    setTimeout(draw, Math.max(0, last + 100 - Date.now()));
  }
  function draw() {
    var s = latest, changes = {};
    latest = null;
    last = Date.now();
    changes[ix("waypoints")] = {x: s.waypoints.x, y: s.waypoints.y, z: s.waypoints.z,
                                text: s.waypoints.x.map(function (_, i) { return String(i); })};
    changes[ix("reference")] = {x: H.reference.x.slice(), y: H.reference.y.slice(), z: H.reference.z.slice()};
    changes[ix("path")] = {x: H.path.x.slice(), y: H.path.y.slice(), z: H.path.z.slice()};
    changes[ix("vehicle")] = {x: s.vehicle.x, y: s.vehicle.y, z: s.vehicle.z, "line.color": s.vehicle.line_color};
    changes[ix("reference_point")] = {x: [s.reference_now[0]], y: [s.reference_now[1]], z: [s.reference_now[2]]};
    ["error_n", "error_e", "error_d"].forEach(function (name, j) {
      changes[ix(name)] = {x: H.t.slice(), y: H.error[j].slice()};
    });
    H.input.forEach(function (values, j) { changes[T.length + j] = {x: H.t.slice(), y: values.slice()}; });
    changes[ix("error_cursor")] = {x: [s.now, s.now], y: s.error_span};
    changes[ix("input_cursor")] = {x: [s.now, s.now], y: s.input_span};
    var box = s.scene, layout = {"scene.xaxis.range": box.xaxis.range, "scene.yaxis.range": box.yaxis.range,
                                 "scene.zaxis.range": box.zaxis.range, "scene.aspectratio": box.aspectratio};
    apply(gd, changes, layout).then(function () {
      document.getElementById("live-time").textContent = s.now.toFixed(1) + " s, " + s.state;
      gd.dataset.updates = String(Number(gd.dataset.updates || 0) + 1);
      busy = false;
      schedule();
    });
  }
  connect();
})();
"""


def live_html(*, waypoints, start, input_names, input_title: str = TAU_TITLE, title: str = "auvtrack serve") -> str:
    """The page of ``auvtrack serve --web``: the view's layout with no run yet, fed by :data:`LIVE_SCRIPT`.

    ``waypoints`` (m, 3) are those known when the page is made (the page redraws them from each
    snapshot), ``start`` the vehicle's pose (eta), ``input_names`` the control plot's traces.
    It is read-only: the page sends nothing to the vehicle.
    """
    start = np.asarray(start, dtype=float)
    w = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    length = axis_length(np.vstack([w, start[None, :3]]))
    fig = _figure(waypoints=w, reference=start[None, :3], path=start[None, :3], t=np.zeros(0),
                  error=np.zeros((0, 3)), inputs=np.zeros((0, len(input_names))), input_names=list(input_names), input_title=input_title,
                  eta0=start, eta_d0=start, length=length, title=title)
    script = LIVE_SCRIPT % {"traces": json.dumps(list(TRACES))}
    html = fig.to_html(include_plotlyjs=True, full_html=True, div_id="view", config={"responsive": True},
                       post_script=script)
    banner = ('<div style="font-family:sans-serif;margin:4px 10px">live: <span id="live-status">connecting'
              '</span> &middot; t = <span id="live-time">-</span></div>')
    return html.replace("<body>", "<body>" + banner, 1).replace("<head>", '<head><link rel="icon" href="data:,">', 1)


def finite_or_none(values) -> list:
    """JSON-safe numbers: NaN and inf become None (plotly leaves a gap)."""
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float).ravel()]
