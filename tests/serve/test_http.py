"""The workbench's server over plain HTTP and its WebSocket: bad input gets a message, it
serves nothing but its own files and runs, the token rule, queued runs, a closed page.
Every wait is for an event (a status), with a generous hang guard, never a duration."""
import json
import socket
import time
import urllib.error
import urllib.request

import pytest

from cosim.serve.app import MAX_UPLOAD, is_loopback

pytestmark = pytest.mark.fmu
GUARD_S = 300  # hang guard for a run to reach a status on a busy machine


def call(url, body=None, method=None, raw=None):
    data = raw if raw is not None else (json.dumps(body).encode() if body is not None else None)
    req = urllib.request.Request(url, data=data, method=method or ("POST" if data else "GET"))
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def get_json(url, **kw):
    status, body = call(url, **kw)
    return status, json.loads(body)


def raw_get(base, path):
    """A request line sent as is (urllib would normalise '..' away)."""
    host, port = base.split("//")[1].split(":")
    with socket.create_connection((host, int(port)), timeout=60) as s:
        s.sendall(f"GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n".encode())
        return int(s.recv(4096).split(b" ", 2)[1])


def wait_status(server, rid, wanted):
    end = time.monotonic() + GUARD_S
    while time.monotonic() < end:
        _, d = get_json(f"{server.base}/api/runs/{rid}")
        if d["status"] in wanted:
            return d
        time.sleep(0.05)
    raise AssertionError(f"{rid} never reached {wanted}: {d}")


def test_a_backlog_is_decimated_to_the_newest_and_the_first():
    from cosim.serve.app import decimate
    samples = [(k * 0.002, [k]) for k in range(5000)]
    out = decimate(samples, 400)
    assert len(out) == 400 and out[0] == samples[0] and out[-1] == samples[-1]
    assert all(a[0] < b[0] for a, b in zip(out, out[1:]))
    assert decimate(samples[:10], 400) == samples[:10]


def test_loopback_addresses_need_no_token_others_do():
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")


def test_the_page_and_its_library_are_served_from_the_package(server):
    status, body = call(server.base + "/")
    assert status == 200 and b"uPlot.iife.min.js" in body and b"//cdn" not in body
    status, body = call(server.base + "/static/uPlot.iife.min.js")
    assert status == 200 and len(body) > 10_000


@pytest.mark.parametrize("path", ["/static/../app.py", "/static/%2e%2e/app.py",
                                  "/static/..%2fapp.py", "/runs/x/..%2f..%2fpyproject.toml",
                                  "/runs/../../pyproject.toml", "/../pyproject.toml",
                                  "/static//etc/passwd", "/api/runs/../../etc/passwd"])
def test_no_path_leads_out_of_its_files(server, path):
    assert raw_get(server.base, path) in (400, 404, 405)


@pytest.mark.parametrize("form,message", [
    ({"scenario": "nope"}, "scenario: 'nope' is not a shipped scenario"),
    ({"scenario": "rigid-15s", "stop": "abc"}, "stop: 'abc' is not a number"),
    ({"scenario": "rigid-15s", "stop": -1}, "stop: -1 is out of range"),
    ({"scenario": "rigid-15s", "real_time": "x"}, "real-time factor: 'x' is not a number"),
    ({"scenario": "rigid-15s", "environment": "lava"}, "environment: 'lava' is not one of"),
    ({"scenario": "rigid-15s", "controller": "../x.fmu"}, "is not in the controller folders"),
    ({"scenario": "rigid-15s", "parameters": {"controller.kp_q": "1"}}, "kp_q"),
    ({"scenario": "rigid-15s", "parameters": {"controller.kp_f": "soft"}}, "kp_f"),
    ({"scenario": "rigid-15s", "on_close": "explode"}, "on_close"),
])
def test_bad_input_is_a_one_line_message(server, form, message):
    status, d = get_json(server.base + "/api/runs", body=form)
    if status == 200:  # a problem found when its system is checked: the run says so
        d = wait_status(server, d["id"], ("failed",))
        error = d["error"]
    else:
        assert status == 400
        error = d["error"]
    assert message in error and "\n" not in error and "Traceback" not in error


def test_uploads_are_size_limited_and_checked(server):
    status, d = get_json(server.base + "/api/upload?name=big.toml", raw=b"#" * (MAX_UPLOAD + 1))
    assert status == 413 and "larger than" in d["error"]
    status, d = get_json(server.base + "/api/upload?name=x.toml", raw=b"name = [")
    assert status == 400 and d["error"].startswith("upload x.toml:")
    status, d = get_json(server.base + "/api/upload?name=x.zip", raw=b"PK")
    assert status == 400 and ".toml or .ssp" in d["error"]
    from cosim import api
    text = api.shipped_scenarios()["rigid-15s"].read_text().replace(
        'name = "rigid-15s"', 'name = "mine"')
    status, d = get_json(server.base + "/api/upload?name=mine.toml", raw=text.encode())
    assert status == 200 and d["scenario"].endswith("/mine")
    status, run = get_json(server.base + "/api/runs", body={"scenario": d["scenario"], "stop": 0.2})
    assert wait_status(server, run["id"], ("completed", "failed"))["status"] == "completed"


def test_no_fmu_but_the_projects_and_the_folders_given(server, tmp_path):
    from cosim import api
    rogue = tmp_path / "Rogue.fmu"
    rogue.write_bytes(b"PK")
    text = api.shipped_scenarios()["rigid-15s"].read_text().replace(
        'fmu = "RigidEnvironment"', f'fmu = "{rogue}"')
    status, d = get_json(server.base + "/api/upload?name=rogue.toml", raw=text.encode())
    assert status == 200
    status, e = get_json(server.base + "/api/runs", body={"scenario": d["scenario"]})
    assert status == 400 and "fmus.environment.fmu" in e["error"] and "--controllers" in e["error"]
    status, e = get_json(server.base + "/api/runs", body={"scenario": "rigid-15s",
                                                          "environment": str(rogue)})
    assert status == 400 and "is not one of rigid, deformable, nonuniform" in e["error"]


def test_a_run_is_kept_as_a_normal_run_and_only_its_files_are_served(server):
    status, d = get_json(server.base + "/api/runs", body={"scenario": "rigid-15s", "stop": 0.5})
    assert status == 200
    d = wait_status(server, d["id"], ("completed", "failed"))
    assert d["status"] == "completed", d
    assert d["files"] == ["rigid-15s.csv", "rigid-15s.json", "rigid-15s.png"]
    status, body = call(f"{server.base}/runs/{d['id']}/rigid-15s.json")
    assert status == 200 and json.loads(body)["t_end"] == 0.5
    assert (server.out / d["id"] / "rigid-15s.csv").is_file()
    assert call(f"{server.base}/runs/{d['id']}/other.json")[0] == 404
    status, s = get_json(f"{server.base}/api/runs/{d['id']}/series")
    assert status == 200 and "controller.force_des" in s["names"]


def test_a_controller_from_the_folder_given(server):
    _, o = get_json(server.base + "/api/options")
    assert o["controllers"] == ["MyController.fmu"]
    _, d = get_json(server.base + "/api/runs", body={"scenario": "rigid-15s", "stop": 0.2,
                                                     "controller": "MyController.fmu"})
    d = wait_status(server, d["id"], ("completed", "failed"))
    assert d["status"] == "completed", d
    _, doc = get_json(f"{server.base}/runs/{d['id']}/rigid-15s.json")
    assert doc["fmus"]["controller"]["fmu"].endswith("MyController.fmu")


def test_parameters_come_with_units_ranges_and_descriptions(server):
    status, p = get_json(server.base + "/api/parameters?scenario=rigid-15s")
    assert status == 200 and set(p) == {"plant", "controller", "environment"}
    kp = next(r for r in p["controller"] if r["name"] == "kp_f")
    assert kp["unit"] == "1" and "force loop" in kp["description"] and "min" in kp
    dur = next(r for r in p["controller"] if r["name"] == "duration")
    assert dur["value"] == 15.0  # the scenario's value beside the model's start


def test_more_runs_than_workers_are_queued_and_stop_works(server):
    """Two workers: two paced runs hold them, a third waits in the queue until one stops."""
    ids = []
    for _ in range(3):
        _, d = get_json(server.base + "/api/runs", body={"scenario": "rigid-15s", "stop": 60,
                                                         "real_time": 1, "on_close": "finish"})
        ids.append(d["id"])
    wait_status(server, ids[0], ("running",))
    wait_status(server, ids[1], ("running",))
    assert get_json(f"{server.base}/api/runs/{ids[2]}")[1]["status"] == "queued"
    assert get_json(f"{server.base}/api/runs/{ids[0]}/pause", body={})[1]["status"] == "paused"
    get_json(f"{server.base}/api/runs/{ids[0]}/stop", body={})
    get_json(f"{server.base}/api/runs/{ids[1]}/stop", body={})
    assert wait_status(server, ids[0], ("stopped", "failed"))["status"] == "stopped"
    wait_status(server, ids[2], ("running",))
    get_json(f"{server.base}/api/runs/{ids[2]}/stop", body={})
    d = wait_status(server, ids[2], ("stopped",))
    assert d["files"]  # a stopped run keeps what it recorded
    status, e = get_json(f"{server.base}/api/runs/{ids[2]}/override",
                         body={"name": "plant.L0", "value": 1})
    assert status == 400 and "cannot be steered" in e["error"]


@pytest.mark.parametrize("on_close,final", [("stop", "stopped"), ("finish", "completed")])
def test_a_closed_page_stops_its_run_or_leaves_it_as_chosen(server, on_close, final):
    import asyncio

    import websockets
    _, d = get_json(server.base + "/api/runs", body={"scenario": "rigid-15s", "stop": 2,
                                                     "real_time": 2, "on_close": on_close})

    async def watch_then_leave():
        url = server.base.replace("http", "ws") + f"/api/runs/{d['id']}/stream"
        async with websockets.connect(url) as ws:
            while True:  # until the first data: the run is under way
                msg = json.loads(await asyncio.wait_for(ws.recv(), GUARD_S))
                if msg["type"] == "data":
                    return
    asyncio.run(watch_then_leave())
    assert wait_status(server, d["id"], ("stopped", "completed", "failed"))["status"] == final


def test_the_token_rule(tmp_path):
    from tests.serve.conftest import Server
    s = Server(["--token"], tmp_path)
    try:
        assert "?token=" in s.url
        token = s.url.split("token=")[1]
        assert call(s.base + "/")[0] == 401
        assert call(s.base + "/api/options")[0] == 401
        assert call(s.base + "/api/options?token=wrong")[0] == 403
        assert call(f"{s.base}/api/options?token={token}")[0] == 200
        status, _ = call(s.url)
        assert status == 200
        import asyncio

        import websockets

        async def ws(q):
            try:
                async with websockets.connect(s.base.replace("http", "ws") +
                                              f"/api/runs/x/stream{q}") as w:
                    return json.loads(await w.recv())["type"]
            except websockets.exceptions.InvalidStatus as exc:
                return exc.response.status_code
            except websockets.exceptions.ConnectionClosed as exc:
                return exc.rcvd.code if exc.rcvd else None
        assert asyncio.run(ws("")) in (403, 4401)
        assert asyncio.run(ws("?token=wrong")) in (403, 4403)
        assert asyncio.run(ws(f"?token={token}")) == "error"  # in: no such run
    finally:
        s.stop()


def test_a_page_that_reads_nothing_neither_slows_nor_stalls_the_run(server):
    """A WebSocket client that never reads while a whole free run goes: the run completes
    as if unwatched (its sender waits on that client alone), and what the client gets when
    it reads at last is a few messages of at most MAX_POINTS samples, not the backlog."""
    import asyncio

    import websockets

    from cosim.serve.app import MAX_POINTS
    _, d = get_json(server.base + "/api/runs", body={"scenario": "rigid-15s"})

    async def stall_then_read():
        url = server.base.replace("http", "ws") + f"/api/runs/{d['id']}/stream"
        async with websockets.connect(url, max_size=None, max_queue=1) as ws:
            done = await asyncio.to_thread(wait_status, server, d["id"],
                                           ("completed", "failed"))
            sizes = []
            while True:
                msg = json.loads(await asyncio.wait_for(ws.recv(), GUARD_S))
                if msg["type"] == "data":
                    sizes.append(len(msg["t"]))
                if msg["type"] == "done":
                    return done, sizes
    done, sizes = asyncio.run(stall_then_read())
    assert done["status"] == "completed" and done["t"] == 15.0
    assert sizes and max(sizes) <= MAX_POINTS
