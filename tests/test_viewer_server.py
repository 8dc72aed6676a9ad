"""Endpoint tests: a real HTTP client against the viewer server on 127.0.0.1 (ephemeral port)."""
from __future__ import annotations

import http.client
import io
import json
import time

import numpy as np
import pytest
from PIL import Image

from doduo.viewer import build_session, make_server, serve_in_thread
from doduo.viewer.server import MAX_BODY
from fakes import tiny_model
from test_viewer_support import image_pair


@pytest.fixture(scope="module")
def setup():
    model, pair = tiny_model(), image_pair()
    session = build_session(model, *pair, names=("a.png", "b.png"))
    server = make_server(session, "127.0.0.1", 0)
    serve_in_thread(server)
    yield model, pair, server
    server.shutdown()
    server.server_close()


def request(server, method, path, body=None, headers=None):
    conn = http.client.HTTPConnection("127.0.0.1", server.server_port, timeout=10)
    try:
        conn.request(method, path, body=body, headers=headers or {})
        r = conn.getresponse()
        return r.status, dict(r.getheaders()), r.read()
    finally:
        conn.close()


def get_json(server, path):
    status, _, body = request(server, "GET", path)
    return status, json.loads(body)


def test_page_and_code(setup):
    server = setup[2]
    status, headers, body = request(server, "GET", "/")
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    assert b"doduo viewer" in body and b'src="static/viewer.js"' in body
    assert "default-src 'none'" in headers["Content-Security-Policy"]
    for path, ctype in (("/static/viewer.js", "text/javascript"), ("/static/viewer.css", "text/css")):
        status, headers, body = request(server, "GET", path)
        assert status == 200 and headers["Content-Type"].startswith(ctype) and len(body) > 1000
    status, headers, body = request(server, "HEAD", "/static/viewer.js")
    assert status == 200 and body == b"" and int(headers["Content-Length"]) > 1000


def test_images_are_the_inputs_and_layers_have_their_size(setup):
    _, (src, dst), server = setup
    for path, ref in (("/image/src.png", src), ("/image/dst.png", dst)):
        status, headers, body = request(server, "GET", path)
        assert status == 200 and headers["Content-Type"] == "image/png"
        np.testing.assert_array_equal(np.asarray(Image.open(io.BytesIO(body))), ref)
    for name in ("flow", "warped", "fb", "confidence"):
        status, _, body = request(server, "GET", f"/layer/{name}.png")
        assert status == 200 and Image.open(io.BytesIO(body)).size == (src.shape[1], src.shape[0])


def test_meta(setup):
    status, meta = get_json(setup[2], "/api/meta")
    assert status == 200
    assert meta["size"] == [250, 240] and meta["working_size"] == [256, 240] and meta["grid"] == [32, 30]
    assert meta["has_candidates"] and meta["names"] == {"src": "a.png", "dst": "b.png"}
    assert 5 <= meta["mean_candidates"] <= 15  # 1% of 960 target cells (ties can add a few)
    assert meta["images"]["src"] == "image/src.png"


def test_point_equals_match(setup):
    model, pair, server = setup
    for x, y in ((120.0, 130.0), (-0.5, -0.5), (239.5, 249.5), (17.25, 201.75)):
        status, j = get_json(server, f"/api/point?x={x}&y={y}")
        assert status == 200, j
        ref = model.match(*pair, np.array([[x, y]]))
        np.testing.assert_allclose(j["target"], ref.points[0].numpy(), atol=1e-3)
        dense = model.match_from(model.predict(*pair), np.array([[x, y]], np.float32))  # the cached dense pass
        assert j["confidence"] == pytest.approx(float(dense.confidence[0]), abs=1e-6)
        assert sum(j["candidates"]["prob"]) == pytest.approx(1.0, abs=1e-4)
        assert all(0 <= c < 960 for c in j["candidates"]["cells"])


def test_match_many_points(setup):
    model, pair, server = setup
    pts = [[10, 20], [100.5, 200.25], [230, 5]]
    status, _, body = request(server, "POST", "/api/match", json.dumps({"points": pts}),
                                    {"Content-Type": "application/json"})
    assert status == 200, body
    j = json.loads(body)
    ref = model.match(*pair, np.array(pts, np.float32))
    np.testing.assert_allclose(j["points"], ref.points.numpy(), atol=1e-3)
    dense = model.match_from(model.predict(*pair), np.array(pts, np.float32))  # the cached dense pass
    np.testing.assert_allclose(j["confidence"], dense.confidence.numpy(), atol=1e-6)
    assert len(j["fb_error"]) == 3


@pytest.mark.parametrize("query, words", [
    ("x=-5&y=3", "outside"), ("x=10&y=250", "outside"), ("x=abc&y=3", "not a number"), ("x=1", "y="),
    ("x=nan&y=1", "finite"), ("x=1&x=2&y=3", "exactly one"), ("", "x="),
])
def test_bad_point_queries_are_400(setup, query, words):
    status, j = get_json(setup[2], f"/api/point?{query}")
    assert status == 400 and words in j["error"], j


@pytest.mark.parametrize("body, words", [
    (b"{not json", "malformed JSON"), (b"\xff\xfe", "malformed JSON"), (b"[1, 2]", "JSON object"),
    (b'{"points": [[1, 2, 3]]}', "two numbers"), (b'{"points": [[1, true]]}', "two numbers"),
    (b'{"points": []}', "empty"), (b'{"points": [[1e9, 2]]}', "outside"), (b'{"points": [[1e400, 2]]}', "two numbers"),
    (b'{"points": [[' + b"9" * 400 + b', 2]]}', "two numbers"), (b'{"points": [[NaN, 2]]}', "two numbers"),
    (b'{"points": [[1, 2]' + b", [1, 2]" * 10001 + b"]}", "at most"), (b'{"points": "1,2"}', "JSON object"),
])
def test_bad_match_bodies_are_400(setup, body, words):
    status, _, out = request(setup[2], "POST", "/api/match", body, {"Content-Type": "application/json"})
    assert status == 400 and words in json.loads(out)["error"], out


def test_size_type_and_method_errors(setup):
    server = setup[2]
    conn = http.client.HTTPConnection("127.0.0.1", server.server_port, timeout=10)
    conn.putrequest("POST", "/api/match")
    conn.putheader("Content-Type", "application/json")
    conn.putheader("Content-Length", str(MAX_BODY + 1))  # announced, never sent: must not be read
    conn.endheaders()
    r = conn.getresponse()
    assert r.status == 413 and "exceeds" in json.loads(r.read())["error"]
    conn.close()
    conn = http.client.HTTPConnection("127.0.0.1", server.server_port, timeout=10)
    conn.putrequest("POST", "/api/match")
    conn.endheaders()  # no Content-Length
    assert conn.getresponse().status == 411
    conn.close()
    status, _, _ = request(server, "POST", "/api/match", b'{"points": [[1, 2]]}', {"Content-Type": "text/plain"})
    assert status == 415
    status, headers, _ = request(server, "PUT", "/api/match", b"{}")
    assert status == 405 and headers["Allow"] == "POST"
    status, headers, _ = request(server, "DELETE", "/api/meta")
    assert status == 405 and headers["Allow"] == "GET, HEAD"
    assert request(server, "POST", "/api/meta", b"{}", {"Content-Type": "application/json"})[0] == 405
    assert request(server, "POST", "/nothing", b"{}", {"Content-Type": "application/json"})[0] == 404


@pytest.mark.parametrize("path", [
    "/static/../../pyproject.toml", "/..%2f..%2fpyproject.toml", "/static/%2e%2e/%2e%2e/pyproject.toml",
    "/static/index.html", "/static/", "/image/../inspect.py", "/etc/passwd", "//etc/passwd", "/api/../README.md",
    "/viewer.js", "/image/src.jpg",
])
def test_nothing_outside_the_session_is_served(setup, path):
    status, _, body = request(setup[2], "GET", path)
    assert status == 404 and b"[project]" not in body and b"root:" not in body


def test_foreign_host_header_is_refused(setup):
    status, _, body = request(setup[2], "GET", "/api/meta", headers={"Host": "evil.example:80"})
    assert status == 400 and b"Host" in body
    assert request(setup[2], "GET", "/api/meta", headers={"Host": "localhost:1234"})[0] == 200


def test_per_click_latency_is_well_under_100_ms(setup):
    server = setup[2]
    conn = http.client.HTTPConnection("127.0.0.1", server.server_port, timeout=10)
    g = np.random.default_rng(0)
    times = []
    for x, y in zip(g.uniform(0, 239, 100), g.uniform(0, 249, 100), strict=True):
        t0 = time.perf_counter()
        conn.request("GET", f"/api/point?x={x:.2f}&y={y:.2f}")
        r = conn.getresponse()
        r.read()
        times.append(time.perf_counter() - t0)
        assert r.status == 200
    conn.close()
    ms = 1000 * np.array(times)
    print(f"/api/point round trip: median {np.median(ms):.2f} ms, p95 {np.percentile(ms, 95):.2f} ms")
    assert np.median(ms) < 100
