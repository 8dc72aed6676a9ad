"""The viewer under load (issue 16): a burst of clients posting large requests is answered in full, and
idle connections are closed (their threads end) instead of piling up."""
from __future__ import annotations

import http.client
import json
import socket
import threading

import numpy as np
import pytest

from doduo.viewer import build_session, make_server, serve_in_thread
from doduo.viewer import server as server_module
from fakes import tiny_model
from test_viewer_support import image_pair


@pytest.fixture(scope="module")
def session():
    return build_session(tiny_model(), *image_pair(), names=("a.png", "b.png"))


def _serve(session, monkeypatch, timeout: float):
    monkeypatch.setattr(server_module, "CONNECTION_TIMEOUT", timeout)
    srv = make_server(session, "127.0.0.1", 0)
    serve_in_thread(srv)
    return srv


def test_burst_of_clients_with_10000_points_each_all_answered(session, monkeypatch):
    srv = _serve(session, monkeypatch, timeout=30.0)
    assert srv.request_queue_size >= 128
    h, w = image_pair()[0].shape[:2]
    rng = np.random.default_rng(0)
    body = json.dumps({"points": np.stack([rng.uniform(0, w - 1, 10_000), rng.uniform(0, h - 1, 10_000)], 1).tolist()})
    statuses, errors = [], []
    start = threading.Barrier(50)

    def client() -> None:
        start.wait()
        try:
            conn = http.client.HTTPConnection("127.0.0.1", srv.server_port, timeout=120)
            conn.request("POST", "/api/match", body=body, headers={"Content-Type": "application/json"})
            r = conn.getresponse()
            statuses.append((r.status, len(json.loads(r.read())["points"])))
            conn.close()
        except OSError as exc:  # a reset connection
            errors.append(repr(exc))

    threads = [threading.Thread(target=client) for _ in range(50)]
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=300)
    finally:
        srv.shutdown()
        srv.server_close()
    assert errors == [] and statuses == [(200, 10_000)] * 50


def test_idle_connections_are_closed(session, monkeypatch):
    srv = _serve(session, monkeypatch, timeout=0.5)
    try:
        idle = [socket.create_connection(("127.0.0.1", srv.server_port), timeout=10) for _ in range(5)]
        for s in idle:
            assert s.recv(1) == b""  # the server closed it (blocks until then; 10 s would raise)
            s.close()
        status = http.client.HTTPConnection("127.0.0.1", srv.server_port, timeout=10)
        status.request("GET", "/api/meta")
        assert status.getresponse().status == 200  # and it still serves
    finally:
        srv.shutdown()
        srv.server_close()
