"""``auvtrack serve --web HOST:PORT``: the view of the live vehicle in a browser, fed over a WebSocket.

``http://HOST:PORT/`` is the page of :func:`auvtrack.plots.view.live_html` (the layout of
``auvtrack view``, plotly inlined); ``ws://HOST:PORT/ws`` sends it a snapshot of the vehicle
:data:`RATE` times a second of wall time: the way-points, the path and the reference so far,
the vehicle's pose, the error and the control input of the last :data:`PLOT_SECONDS`
simulated seconds.  The page is read-only: what a client sends is never read.

The web server runs in threads of its own (``websockets``' threaded server); the MAVLink
loop only appends to a history under a lock (:meth:`WebView.record`), so a slow browser
cannot slow the vehicle.  Every socket is on loopback unless ``allow_remote``.
"""

from __future__ import annotations

import collections
import http
import json
import threading
import time

import numpy as np

from auvtrack.errors import ConfigurationError
from auvtrack.live.link import check_host
from auvtrack.optional import require
from auvtrack.plots.view import (
    TAU_NAMES,
    TAU_TITLE,
    THRUST_TITLE,
    axis_length,
    body_axes,
    display,
    finite_or_none,
    live_html,
    scene_box,
    value_span,
)

__all__ = ["WebView", "check_web_address", "RATE", "PLOT_SECONDS"]

#: snapshots a second [Hz, wall time]
RATE = 10.0
#: the plots show the last this many simulated seconds
PLOT_SECONDS = 60.0
#: the path and the reference keep a point every PATH_SPACING simulated seconds, at most PATH_POINTS of them
PATH_SPACING = 0.25
PATH_POINTS = 4000
#: the plots' samples are PLOT_SPACING simulated seconds apart
PLOT_SPACING = 0.1


def check_web_address(address: str, *, allow_remote: bool = False) -> tuple[str, int]:
    """(host, port) of ``--web HOST:PORT``: a port in 1..65535 and a loopback host unless ``allow_remote``.

    Raises
    ------
    ConfigurationError
        Naming what is wrong (``field`` ``"web"``).
    """
    host, sep, port = str(address).rpartition(":")
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ConfigurationError(f"--web {address!r}; allowed: HOST:PORT with a port in 1 to 65535 (e.g. "
                                 "127.0.0.1:8765)", field="web")
    check_host(host, address, "web", "the page is served", allow_remote=allow_remote)
    return host, int(port)


class WebView:
    """The live page and its WebSocket for one :class:`~auvtrack.live.vehicle.LiveVehicle`.

    Parameters
    ----------
    vehicle : LiveVehicle
        The vehicle whose state :meth:`record` reads (in the MAVLink loop's thread).
    address : str
        ``HOST:PORT`` (:func:`check_web_address`).
    allow_remote : bool
        Allow a host that is not a loopback address.
    """

    def __init__(self, vehicle, address: str, *, allow_remote: bool = False):
        sync_server = require("websockets.sync.server", "live", "the live web view (auvtrack serve --web)")
        self.host, self.port = check_web_address(address, allow_remote=allow_remote)
        self.vehicle = vehicle
        thrusters = list(vehicle.vehicle.thrusters)
        self._thrust = bool(thrusters)
        names = [getattr(th, "name", f"T{i + 1}") for i, th in enumerate(thrusters)] if thrusters else list(TAU_NAMES)
        self._start = np.array(vehicle.eta, dtype=float)
        self._length = axis_length(self._start[None, :3])
        self.page = live_html(waypoints=self._start[None, :3], start=self._start, input_names=names,
                              input_title=THRUST_TITLE if self._thrust else TAU_TITLE,
                              title=f"auvtrack serve: {vehicle.vehicle.name}")
        self._lock = threading.Lock()
        self._path: collections.deque = collections.deque(maxlen=PATH_POINTS)
        self._reference: collections.deque = collections.deque(maxlen=PATH_POINTS)
        self._plots: collections.deque = collections.deque(maxlen=int(round(PLOT_SECONDS / PLOT_SPACING)) + 1)
        self._next_path = self._next_plot = -1.0
        self._counts = {"path": 0, "reference": 0, "plots": 0}     # points ever appended to each history
        self._state = self._snapshot_state()
        self.sent = 0
        try:
            # a browser sends the page's origin: only the page's own may open the stream (another site the user
            # visits could read the telemetry otherwise); clients that are not browsers send none
            origins = [None, f"http://{self.host}:{self.port}", f"http://localhost:{self.port}",
                       f"http://127.0.0.1:{self.port}"]
            self.server = sync_server.serve(self._connection, self.host, self.port, process_request=self._http,
                                            max_size=4096, server_header="auvtrack", ping_interval=None,
                                            origins=origins)
        except OSError as exc:
            raise ConfigurationError(f"--web {address}: cannot listen there ({exc.strerror or exc})",
                                     field="web") from None
        self._thread = threading.Thread(target=self.server.serve_forever, name="auvtrack-web", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    # -- the MAVLink loop's side ----------------------------------------------------------------
    def record(self) -> None:
        """Keep the vehicle's state of this step for the page (called after each control step)."""
        v = self.vehicle
        ref = v.reference
        eta_d = None if ref is None else np.asarray(ref[0], dtype=float)
        t = float(v.t)
        state = self._snapshot_state()
        with self._lock:
            self._state = state
            if t >= self._next_path:
                self._next_path = t + PATH_SPACING
                self._path.append(v.eta[:3].tolist())
                self._counts["path"] += 1
                if eta_d is not None:
                    self._reference.append(eta_d[:3].tolist())
                    self._counts["reference"] += 1
            if t >= self._next_plot and eta_d is not None:
                self._next_plot = t + PLOT_SPACING
                error = finite_or_none(v.eta[:3] - eta_d[:3])
                inputs = finite_or_none(v.thrust if self._thrust else v.tau)
                self._plots.append((t, error, inputs))
                self._counts["plots"] += 1

    def _snapshot_state(self) -> dict:
        v = self.vehicle
        ref = v.reference
        eta_d = np.asarray(ref[0], dtype=float) if ref is not None else np.asarray(v.eta, dtype=float)
        if v.failed:
            state = f"stopped: {v.failed}"
        elif not v.armed:
            state = "disarmed"
        elif not v.started:
            state = "armed, holding its start"
        elif v.finished:
            state = "mission complete: holding"
        else:
            state = f"flying to item {v.current_seq}"
        points = [tuple(self._start[:3])] if not v.items else v.waypoint_positions
        return dict(now=float(v.t), state=state, eta=np.asarray(v.eta, dtype=float).copy(),
                    reference_now=list(display(eta_d[:3])), waypoints=np.asarray(points, dtype=float))

    # -- the web server's side ------------------------------------------------------------------
    def snapshot(self, sent: dict | None = None) -> tuple[str, dict]:
        """The JSON message of the vehicle now, and the history's counts it brings the page to.

        With ``sent`` None (a page that has nothing yet) it carries the whole history kept
        (``"full": true``); with the counts an earlier message returned, only the points
        appended since (a message stays a few kB, so a slow page does not fall behind a
        backlog of large ones).  The page appends the points and drops the oldest beyond
        ``limits``.
        """
        with self._lock:
            s = dict(self._state)
            counts = dict(self._counts)
            new = {name: _tail(history, counts[name] - (0 if sent is None else sent[name]))
                   for name, history in (("path", self._path), ("reference", self._reference),
                                         ("plots", self._plots))}
            window = list(self._plots)
            path = list(self._path)
        n_in = len(self.vehicle.thrust) if self._thrust else 6
        plots = new["plots"]
        wx, wy, wz = display(s["waypoints"])
        length = max(self._length, axis_length(s["waypoints"]))
        span_e = value_span(np.array([p[1] for p in window], dtype=float))
        span_u = value_span(np.array([p[2] for p in window], dtype=float))
        box_points = [s["waypoints"].reshape(-1, 3), s["eta"][None, :3]]
        if path:
            box_points.append(np.asarray(path))
        msg = dict(full=sent is None, now=s["now"], state=s["state"], wall=time.time(),
                   limits=dict(path=PATH_POINTS, plots=self._plots.maxlen),
                   waypoints=dict(x=wx, y=wy, z=wz), vehicle=body_axes(s["eta"], length),
                   reference_now=s["reference_now"],
                   path=_columns(new["path"]), reference=_columns(new["reference"]),
                   t=[p[0] for p in plots], error=[[p[1][j] for p in plots] for j in range(3)],
                   input=[[p[2][j] for p in plots] for j in range(n_in)],
                   error_span=span_e, input_span=span_u, scene=scene_box(np.vstack(box_points)))
        return json.dumps(msg, allow_nan=False, default=_finite), counts

    def _http(self, connection, request):
        if request.path == "/ws":
            return None                                   # on to the WebSocket handshake
        if request.path in ("/", "/index.html"):
            response = connection.respond(http.HTTPStatus.OK, self.page)
            del response.headers["Content-Type"]            # respond() made it text/plain
            response.headers["Content-Type"] = "text/html; charset=utf-8"
            response.headers["Cache-Control"] = "no-store"
            return response
        return connection.respond(http.HTTPStatus.NOT_FOUND, "not found: the page is / and its stream /ws\n")

    def _connection(self, connection) -> None:
        """Send a snapshot every 1 / RATE s until the client leaves (its messages are never read)."""
        closed = require("websockets.exceptions", "live", "the live web view").ConnectionClosed
        period = 1.0 / RATE
        tick = time.monotonic()
        sent = None
        try:
            while True:
                message, sent = self.snapshot(sent)
                connection.send(message)
                self.sent += 1
                tick += period
                time.sleep(max(0.0, tick - time.monotonic()))
        except closed:
            return

    def close(self) -> None:
        self.server.shutdown()
        self._thread.join(timeout=5.0)


def _tail(history, n: int) -> list:
    """The last ``n`` entries of a deque (all of it when ``n`` exceeds its length)."""
    if n <= 0:
        return []
    return list(history)[-n:] if n < len(history) else list(history)


def _columns(points: list) -> dict:
    """Scene coordinates of NED points as {x, y, z} lists (empty lists for none)."""
    if not points:
        return dict(x=[], y=[], z=[])
    x, y, z = display(np.asarray(points, dtype=float))
    return dict(x=x, y=y, z=z)


def _finite(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON")
