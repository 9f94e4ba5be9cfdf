"""scripts/replay.py: the HTML replay of a bag, checked in a real browser (headless Chromium over DevTools).

The bags are written here directly (rosbags writer, the suite's own message conversions): a single vehicle
with every topic the suite records, and a fleet bag with the topics future bags may add (namespaces, sonar,
estimated obstacles, thruster commands, a current). The browser test opens the page, moves the slider with
real mouse events, and checks that the vehicle marker and the time-plot cursors moved, with no console
error. It is skipped only when no Chromium binary exists (CI installs Debian's `chromium` in .ci/run).

    python test/test_replay.py --screenshot BAG OUT.png [--t SECONDS]   # the README's screenshot
"""

from __future__ import annotations

import base64
import fcntl
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REPLAY = ROOT / "scripts" / "replay.py"
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
PERIOD = 0.2


# --- bags ----------------------------------------------------------------------------------------


class BagWriter:
    """A rosbag2 written with rosbags, messages serialised by rclpy; log times in ns."""

    def __init__(self, path: Path, storage: str = "mcap"):
        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore

        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self.writer = Writer(path, version=9, storage_plugin=plugin)
        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.conns: dict[str, object] = {}

    def __enter__(self):
        self.writer.open()
        return self

    def __exit__(self, *exc):
        self.writer.close()

    def write(self, topic: str, msg, log_ns: int) -> None:
        from rclpy.serialization import serialize_message

        if topic not in self.conns:
            module = type(msg).__module__.split(".")
            msgtype = f"{module[0]}/msg/{type(msg).__name__}"
            self.conns[topic] = self.writer.add_connection(topic, msgtype, typestore=self.store)
        self.writer.write(self.conns[topic], log_ns, serialize_message(msg))


def diag(name: str, values: dict, t: float, message: str = "ok"):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from auv_msgs_py import conversions as cv

    status = DiagnosticStatus(name=name, message=message, hardware_id="auv-mpc",
                              values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])
    arr = DiagnosticArray(status=[status])
    arr.header.stamp = cv.sec_to_time(t)
    return arr


def write_mission_bag(path: Path, steps: int = 50, storage: str = "mcap", ns: str = "",
                      extras: bool = False, writer: BagWriter | None = None, y_offset: float = 0.0) -> None:
    """A lock-step-like mission: log times 10 ms apart (wall), header stamps 0.2 s apart (sim).

    The vehicle drives along y = 0.5 sin(x) from x = -2.5 to 2.5; obstacle 1 is static, obstacle 2 moves
    from t = 3 s; the planner re-solves at steps 0 (initial), 10 (hazard_departed), 15 (obstacle moves)
    and every 20 steps (sequence_exhausted); the tracker falls back once, at step 30. ``extras`` adds
    sonar, estimated obstacles, thruster commands and a current.
    """
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import LaserScan
    from std_msgs.msg import Float64MultiArray

    from auv_core.obstacles import ObstacleState
    from auv_core.plan import Plan
    from auv_msgs_py import conversions as cv

    def run(w: BagWriter) -> None:
        base = 1_700_000_000_000_000_000
        solves = 0
        for k in range(steps):
            t = k * PERIOD
            log = base + k * 10_000_000
            s = k / max(1, steps - 1)
            x, y = -2.5 + 5.0 * s, 0.5 * math.sin(-2.5 + 5.0 * s) + y_offset
            psi = math.atan2(0.5 * math.cos(x) * 5.0, 5.0)
            w.write(f"{ns}/odom", cv.state_to_odometry([x, y, psi, 0.5, 0.0, 0.0], t), log + 1)
            moving = t >= 3.0
            c2 = (0.8 - (0.2 * (t - 3.0) if moving else 0.0), 0.8 + y_offset)
            obstacles = [ObstacleState(1, (-0.6, -0.5 + y_offset), 0.3, (0.0, 0.0)),
                         ObstacleState(2, c2, 0.3, (-0.2, 0.0) if moving else (0.0, 0.0))]
            w.write(f"{ns}/obstacles", cv.obstacles_to_markers(obstacles, t), log + 2)
            cause = "initial" if k == 0 else "hazard_departed" if k == 10 else (
                "obstacle_set_changed" if k == 15 else "sequence_exhausted" if k % 20 == 0 else "")
            if cause:
                solves += 1
                times = t + PERIOD * np.arange(11)
                xs = x + 0.5 * PERIOD * np.arange(11)
                poses = np.column_stack([xs, 0.5 * np.sin(xs) + y_offset, np.zeros(11)])
                w.write(f"{ns}/plan", cv.plan_to_path(Plan(times, poses)), log + 3)
            w.write("/diagnostics", diag(f"{ns}/empc_planner", {
                "t": t, "solved": bool(cause), "cause": cause, "solves": solves, "kappa": int(k >= 12),
                "hazard": 0.1 * s, "hazard_rate": 0.05, "solve_ms": 1.5 if cause else 0.0}, t,
                "solved" if cause else "following_plan"), log + 4)
            w.write("/diagnostics", diag(f"{ns}/empc_planner/inputs", {  # a node part's status: no series
                "odom_accepted": k + 1, "odom_rejected": 0}, t), log + 4)
            tau = [200.0 * math.cos(t), 50.0 * math.sin(t), 10.0 * math.sin(2 * t)]
            w.write(f"{ns}/cmd_wrench", cv.tau_to_wrench(tau, t), log + 5)
            w.write("/diagnostics", diag(f"{ns}/lmpc_tracker", {
                "t": t, "solve_ms": 0.2 + 0.01 * k, "fallback": k == 30, "lyapunov_V": 1.0 / (1 + k)}, t),
                log + 6)
            clearance = 0.4 + abs(x - 0.5)
            w.write("/diagnostics", diag(f"{ns}/auv_sim", {
                "sim_time_s": t, "steps": k, "clearance_m": clearance, "min_clearance_m": 0.4,
                "collided": False}, t), log + 7)
            if extras:
                scan = LaserScan(angle_min=-1.0, angle_max=1.0, angle_increment=2.0 / 30, range_min=0.1,
                                 range_max=5.0, ranges=[2.0 + 0.1 * math.sin(j) for j in range(31)])
                scan.ranges[5] = float("inf")  # no return
                scan.header.stamp = cv.sec_to_time(t)
                scan.header.frame_id = "base_link"
                w.write(f"{ns}/sonar", scan, log + 8)
                est = [ObstacleState(1, (-0.55, -0.45 + y_offset), 0.35, (0.0, 0.0))]
                w.write(f"{ns}/obstacles_estimated", cv.obstacles_to_markers(est, t), log + 9)
                w.write(f"{ns}/thrust_cmd", Float64MultiArray(data=[0.1 * k, -0.1 * k, 1.0, 0.5]), log + 9)
                cur = Vector3Stamped()
                cur.header.stamp = cv.sec_to_time(t)
                cur.vector.x, cur.vector.y = 0.1, 0.05
                w.write("/current", cur, log + 9)

    if writer is not None:
        run(writer)
    else:
        with BagWriter(path, storage) as w:
            run(w)


@pytest.fixture(scope="module")
def mission_bag(tmp_path_factory) -> Path:
    bag = tmp_path_factory.mktemp("replay") / "bag"
    write_mission_bag(bag)
    return bag


@pytest.fixture(scope="module")
def fleet_bag(tmp_path_factory) -> Path:
    """Two vehicles under namespaces, with sonar, estimated obstacles, thrusters and a current (sqlite3)."""
    bag = tmp_path_factory.mktemp("fleet") / "bag"
    with BagWriter(bag, "sqlite3") as w:
        write_mission_bag(bag, ns="/falcon", extras=True, writer=w)
        write_mission_bag(bag, ns="/auv2", extras=False, writer=w, y_offset=1.5)
    return bag


def replay(bag: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPLAY), str(bag), "--html", str(out), *args],
                          capture_output=True, text=True, timeout=120)


def page_data(html_file: Path) -> dict:
    text = html_file.read_text()
    m = re.search(r'<script type="application/json" id="replay-data">(.*?)</script>', text, re.S)
    assert m, "no data block in the page"
    return json.loads(m.group(1))


# --- the page's content (no browser) ---------------------------------------------------------------


def test_page_is_self_contained_and_holds_the_mission(mission_bag, tmp_path):
    out = tmp_path / "replay.html"
    proc = replay(mission_bag, out)
    assert proc.returncode == 0, proc.stderr
    assert str(out) in proc.stdout
    text = out.read_text()
    # Nothing fetched from anywhere: no external script, stylesheet, image or font.
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:|#)""", text), "a resource outside the file"
    assert "http://" not in text.replace("http://www.w3.org/2000/svg", "")
    assert "https://" not in text
    d = page_data(out)
    (v,) = d["vehicles"]
    assert len(v["t"]) == 50 and v["t"][0] == 0.0 and v["t"][-1] == pytest.approx(9.8)  # sim time, not wall
    assert [e["cause"] for e in v["events"] if e["kind"] == "solve"] == [
        "initial", "hazard_departed", "obstacle_set_changed", "sequence_exhausted", "sequence_exhausted"]
    assert [e["t"] for e in v["events"] if e["kind"] == "fallback"] == [6.0]
    assert len(v["plans"]) == 5 and v["plans"][1]["t"] == 2.0
    (obstacles,) = d["obstacles"]
    assert obstacles["kind"] == "true" and len(obstacles["snaps"]) == 50
    last = {o[0]: o for o in obstacles["snaps"][-1]}
    assert last[2][4] == pytest.approx(-0.2) and last[1][4] == 0.0  # velocity arrows read back
    panels = {p["id"]: [s["name"] for s in p["series"]] for p in d["panels"]}
    assert panels["wrench"] == ["τ_u [N]", "τ_v [N]", "τ_r [N m]"]
    assert set(panels) >= {"wrench", "hazard", "solve", "clearance"}
    assert "thrusters" not in panels


def test_fleet_bag_draws_every_vehicle_and_topic(fleet_bag, tmp_path):
    out = tmp_path / "fleet.html"
    proc = replay(fleet_bag, out)
    assert proc.returncode == 0, proc.stderr
    d = page_data(out)
    assert [v["label"] for v in d["vehicles"]] == ["auv2", "falcon"]
    falcon = d["vehicles"][1]
    assert len(falcon["scans"]) == 50 and len(falcon["scans"][0]["xy"]) == 2 * 30  # the inf return dropped
    assert {(o["topic"], o["kind"]) for o in d["obstacles"]} == {
        ("/auv2/obstacles", "true"), ("/falcon/obstacles", "true"),
        ("/falcon/obstacles_estimated", "estimated")}
    panels = {p["id"]: [s["name"] for s in p["series"]] for p in d["panels"]}
    assert panels["thrusters"] == [f"falcon thrust_cmd[{k}]" for k in range(4)]
    assert "auv2 τ_u [N]" in panels["wrench"] and "falcon clearance" in panels["clearance"]
    assert all(len(v["events"]) == 6 for v in d["vehicles"])  # per vehicle, from its namespace's nodes
    assert d["currents"][0]["v"][0] == [0.1, 0.05]


def test_long_bag_is_decimated_and_keeps_the_minimum(tmp_path):
    """An hour at 5 Hz: the page stays small, and the clearance minimum survives the decimation."""
    from auv_msgs_py import conversions as cv

    bag = tmp_path / "long"
    steps = 18_000
    with BagWriter(bag) as w:
        for k in range(steps):
            t = k * PERIOD
            w.write("/odom", cv.state_to_odometry([math.cos(t / 60), math.sin(t / 60), t / 60, 0.1, 0, 0], t),
                    k * 1000 + 1)
            clearance = 0.05 if k == 12_345 else 1.0 + 0.5 * math.sin(t / 7)
            w.write("/diagnostics", diag("/auv_sim", {"sim_time_s": t, "clearance_m": clearance,
                                                      "min_clearance_m": 0.05}, t), k * 1000 + 2)
    out = tmp_path / "long.html"
    proc = replay(bag, out)
    assert proc.returncode == 0, proc.stderr
    size = out.stat().st_size
    assert size < 600_000, f"{size} bytes"
    d = page_data(out)
    assert len(d["vehicles"][0]["t"]) <= 4001
    (clear, _) = next(p for p in d["panels"] if p["id"] == "clearance")["series"]
    assert len(clear["y"]) <= 3002 and min(clear["y"]) == 0.05
    assert clear["t"][clear["y"].index(0.05)] == pytest.approx(12_345 * PERIOD)


@pytest.mark.parametrize("clock", ["unstamped", "wall"])
def test_time_axis_without_sim_stamps(clock, tmp_path):
    """Odometry without stamps: the log time is the axis; wall-clock stamps: relative to the first."""
    from std_msgs.msg import Float64MultiArray

    from auv_msgs_py import conversions as cv

    bag = tmp_path / "bag"
    wall0 = 1_765_000_000.0
    with BagWriter(bag) as w:
        for k in range(20):
            t = (0.0 if clock == "unstamped" else wall0 + 0.1 * k)
            log = int((wall0 + 5.0 + 0.1 * k) * 1e9)
            w.write("/odom", cv.state_to_odometry([0.1 * k, 0, 0, 0, 0, 0], t), log)
            w.write("/thrust_cmd", Float64MultiArray(data=[float(k)]), log + 50_000_000)  # no header
    out = tmp_path / "r.html"
    proc = replay(bag, out)
    assert proc.returncode == 0, proc.stderr
    d = page_data(out)
    assert d["vehicles"][0]["t"][:3] == [0.0, 0.1, 0.2] and d["t_end"] == pytest.approx(1.9)
    (thrust,) = next(p for p in d["panels"] if p["id"] == "thrusters")["series"]
    assert thrust["t"][:2] == pytest.approx([0.05, 0.15])  # log time mapped through the odometry


def test_campaign_plots_from_soak_rows_and_bench_json(tmp_path):
    rows = [{"seed": i, "outcome": o, "reason": "", "steps": 40 + i, "solves": 5, "min_clearance_m": c}
            for i, (o, c) in enumerate([("reached", 0.1), ("reached", 0.5), ("timeout", 0.02),
                                        ("appeared_on_vehicle", -0.3), ("collision", -0.01),
                                        ("reached", float("nan"))])]
    (tmp_path / "rows.json").write_text(json.dumps(rows))
    bench = {"steps": 10, "rows": [{"solver": "daqp RTI (chosen)", "ratio_median_to_chosen": 1.0},
                                   {"solver": "ipopt", "ratio_median_to_chosen": 38.0}]}
    (tmp_path / "bench.json").write_text(json.dumps(bench))
    script = ROOT / "scripts" / "campaign_plots.py"
    for args in (["soak", tmp_path / "rows.json"], ["bench-tracker", tmp_path / "bench.json"]):
        proc = subprocess.run([sys.executable, str(script), *map(str, args)], capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
    for name in ("soak_outcomes", "soak_clearance", "soak_time_to_goal", "bench_tracker_ratios"):
        png = tmp_path / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 5000, name
    bad = subprocess.run([sys.executable, str(script), "soak", str(tmp_path / "bench.json")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "not a list of soak rows" in bad.stderr


@pytest.mark.parametrize("case", ["missing", "empty_dir", "not_a_bag", "empty_bag", "no_odometry", "corrupt"])
def test_unreadable_bag_exits_2_with_a_message_and_writes_nothing(case, mission_bag, tmp_path):
    from geometry_msgs.msg import WrenchStamped

    bag = tmp_path / "bag"
    if case == "empty_dir":
        bag.mkdir()
    elif case == "not_a_bag":
        bag.mkdir()
        (bag / "metadata.yaml").write_text("hello: [1, 2\n")
    elif case == "empty_bag":
        with BagWriter(bag):
            pass
    elif case == "no_odometry":
        with BagWriter(bag) as w:
            w.write("/cmd_wrench", WrenchStamped(), 1)
    elif case == "corrupt":
        shutil.copytree(mission_bag, bag)
        for f in bag.glob("*.mcap"):
            f.write_bytes(f.read_bytes()[: 300])
    out = tmp_path / "replay.html"
    proc = replay(bag, out)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    assert proc.stderr.startswith("replay: ") and str(bag) in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr
    expected = {"missing": "no such file", "empty_dir": "no metadata.yaml",
                "not_a_bag": "cannot read metadata", "empty_bag": "empty",
                "no_odometry": "no nav_msgs/msg/Odometry", "corrupt": "cannot read the bag"}
    assert expected[case] in proc.stderr
    assert not out.exists() and not list(tmp_path.glob(".replay.html*"))


# --- a real browser ------------------------------------------------------------------------------


def chromium_binary() -> str | None:
    if os.environ.get("CHROMIUM"):
        return os.environ["CHROMIUM"]
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    return None


def _above_9(fd: int) -> int:
    """The same pipe end on a descriptor >= 10 (the original closed)."""
    high = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return high


class Chromium:
    """Headless Chromium driven over the DevTools protocol on a pipe (--remote-debugging-pipe: fd 3 in,
    fd 4 out, NUL-terminated JSON), so no websocket library is needed."""

    FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             "--disable-dev-shm-usage", "--hide-scrollbars", "--mute-audio", "--force-device-scale-factor=1",
             "--remote-debugging-pipe")

    def __init__(self, binary: str, width: int = 1280, height: int = 900):
        self.profile = tempfile.mkdtemp(prefix="replay-chromium-")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()
        # The child needs the pipes as fds 3 and 4 exactly: lift its ends above 9 (so none of them is
        # 3 or 4 already), then let a shell move them there.
        to_child_r, from_child_w = _above_9(to_child_r), _above_9(from_child_w)
        script = f'exec "$@" 3<&{to_child_r} 4>&{from_child_w} {to_child_r}<&- {from_child_w}>&-'
        argv = ["bash", "-c", script, "bash", binary, *self.FLAGS, f"--user-data-dir={self.profile}",
                f"--window-size={width},{height}", "about:blank"]
        self.log = open(Path(self.profile) / "stderr.txt", "w+")  # noqa: SIM115 (closed in close())
        self.proc = subprocess.Popen(argv, pass_fds=(to_child_r, from_child_w), stdin=subprocess.DEVNULL,
                                     stdout=self.log, stderr=self.log, start_new_session=True)
        os.close(to_child_r)
        os.close(from_child_w)
        self._next = 0
        self._replies: dict[int, dict] = {}
        self.events: list[dict] = []
        self._cv = threading.Condition()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        self.session = None
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
            self.call(domain)
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})

    def _read(self) -> None:
        buf = b""
        while True:
            chunk = os.read(self._from_child, 1 << 16)
            if not chunk:
                break
            buf += chunk
            while b"\0" in buf:
                raw, buf = buf.split(b"\0", 1)
                msg = json.loads(raw)
                with self._cv:
                    if "id" in msg:
                        self._replies[msg["id"]] = msg
                    else:
                        self.events.append(msg)
                    self._cv.notify_all()

    def call(self, method: str, params: dict | None = None, timeout: float = 30.0) -> dict:
        self._next += 1
        msg = {"id": self._next, "method": method, "params": params or {}}
        if self.session and not method.startswith(("Target.", "Browser.")):
            msg["sessionId"] = self.session
        os.write(self._to_child, json.dumps(msg).encode() + b"\0")
        with self._cv:
            if not self._cv.wait_for(lambda: self._next in self._replies or self.proc.poll() is not None,
                                     timeout):
                raise TimeoutError(f"no reply to {method} in {timeout} s")
            reply = self._replies.pop(self._next, None)
        if reply is None:
            raise RuntimeError(f"chromium exited ({self.proc.returncode}): {self.stderr()}")
        if "error" in reply:
            raise RuntimeError(f"{method}: {reply['error']}")
        return reply.get("result", {})

    def eval(self, expression: str):
        result = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True})
        if "exceptionDetails" in result:
            raise RuntimeError(f"{expression!r}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def open(self, url: str, ready: str = "document.body && document.body.dataset.ready === '1'") -> None:
        self.call("Page.navigate", {"url": url})
        deadline = time.monotonic() + 30.0
        while not self.eval(f"!!({ready})"):
            if time.monotonic() > deadline:
                raise TimeoutError(f"page not ready: {url}")
            time.sleep(0.05)

    def click(self, x: float, y: float) -> None:
        for kind in ("mouseMoved", "mousePressed", "mouseReleased"):
            self.call("Input.dispatchMouseEvent",
                      {"type": kind, "x": x, "y": y, "button": "left",
                       "buttons": 0 if kind == "mouseMoved" else 1, "clickCount": 1})

    def errors(self) -> list[str]:
        """Console errors, uncaught exceptions and failed loads reported so far."""
        out = []
        with self._cv:
            events = list(self.events)
        bad = ("error", "assert", "warning")
        for e in events:
            method, p = e.get("method"), e.get("params", {})
            if method == "Runtime.exceptionThrown":
                out.append(json.dumps(p.get("exceptionDetails", {}))[:500])
            elif method == "Runtime.consoleAPICalled" and p.get("type") in bad:
                out.append(" ".join(str(a.get("value", a.get("description"))) for a in p.get("args", [])))
            elif method == "Log.entryAdded" and p.get("entry", {}).get("level") in bad:
                entry = p["entry"]
                out.append(f"{entry.get('source')}: {entry.get('text')} {entry.get('url', '')}")
        return out

    def screenshot(self, path: Path) -> None:
        data = self.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": False})["data"]
        path.write_bytes(base64.b64decode(data))

    def stderr(self) -> str:
        self.log.flush()
        self.log.seek(0)
        return self.log.read()[-3000:]

    def close(self) -> None:
        try:
            if self.proc.poll() is None:
                try:
                    self.call("Browser.close", timeout=5.0)
                except (RuntimeError, TimeoutError, OSError):
                    pass
                try:
                    self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(self.proc.pid, 9)
                    self.proc.wait(timeout=10)
        finally:
            os.close(self._to_child)
            self.log.close()
            shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture
def browser():
    binary = chromium_binary()
    if binary is None:
        pytest.skip("no Chromium binary (chromium, chromium-browser, google-chrome or $CHROMIUM): "
                    "install Debian's `chromium` package, as .ci/run does")
    b = Chromium(binary)
    yield b
    b.close()


STATE_JS = """(() => {
  const q = (s) => document.querySelector(s);
  return {t: window.replay.t, slider: +q('#slider').value, time: q('#time').textContent,
          vehicle: [...document.querySelectorAll('g.vehicle')].map(g => g.getAttribute('transform')),
          cursors: Object.fromEntries([...document.querySelectorAll('line.cursor')]
                                        .map(l => [l.id, +l.getAttribute('x1')])),
          values: [...document.querySelectorAll('.panel-head .val')].map(s => s.textContent),
          obstacles: [...document.querySelectorAll('circle.obstacle')].filter(c => c.style.display !== 'none')
                       .map(c => [c.getAttribute('cx'), c.getAttribute('cy')]),
          plan: [...document.querySelectorAll('polyline.plan')].map(p => p.getAttribute('points')),
          sonar: [...document.querySelectorAll('path.sonar')].map(p => (p.getAttribute('d') || '').length),
          pastResolves: document.querySelectorAll('rect.event:not(.future)').length,
          info: q('#info').textContent};
})()"""


def slider_point(b: Chromium, fraction: float) -> tuple[float, float]:
    box = b.eval("(() => { const r = document.querySelector('#slider').getBoundingClientRect();"
                 " return [r.left, r.top, r.width, r.height]; })()")
    # The thumb's centre travels over the track minus the thumb's width (~16 px in Chromium).
    return box[0] + 8 + fraction * (box[2] - 16), box[1] + box[3] / 2


@pytest.mark.parametrize("which", ["mission", "fleet"])
def test_browser_slider_moves_vehicle_and_cursor_without_errors(which, mission_bag, fleet_bag, browser,
                                                                tmp_path):
    out = tmp_path / f"{which}.html"
    proc = replay(mission_bag if which == "mission" else fleet_bag, out)
    assert proc.returncode == 0, proc.stderr
    browser.open(out.as_uri())
    start = browser.eval(STATE_JS)
    assert start["t"] == 0.0 and start["time"] == "t = 0.00 s"
    assert len(start["vehicle"]) == (1 if which == "mission" else 2)
    assert start["cursors"] and len(set(start["cursors"].values())) == 1  # all cursors at the same time
    assert start["pastResolves"] == (1 if which == "mission" else 2)  # the initial solve(s) at t = 0

    browser.click(*slider_point(browser, 0.75))  # a real click on the slider's track
    moved = browser.eval(STATE_JS)
    t_end = 9.8
    assert moved["t"] == pytest.approx(0.75 * t_end, abs=0.3), moved
    assert moved["slider"] == pytest.approx(moved["t"], abs=0.06)
    assert moved["time"] != start["time"]
    assert all(a != b for a, b in zip(moved["vehicle"], start["vehicle"], strict=True)), "vehicle still"
    for panel, x in moved["cursors"].items():
        assert x > start["cursors"][panel] + 100, f"cursor of {panel} did not follow the slider"
    assert moved["values"] != start["values"]
    assert moved["obstacles"] != start["obstacles"]  # obstacle 2 moves from t = 3 s
    assert moved["plan"] != start["plan"]  # another plan is in force
    assert moved["pastResolves"] > start["pastResolves"]
    assert "sequence_exhausted" in moved["info"] or "obstacle_set_changed" in moved["info"]
    if which == "fleet":
        assert moved["sonar"][0] == 0 and moved["sonar"][1] > 0  # only falcon has a sonar

    # Keyboard and play/pause: space plays, time advances, space pauses.
    browser.eval("document.activeElement.blur()")
    browser.click(*slider_point(browser, 0.0))
    browser.eval("document.activeElement.blur()")
    browser.eval("document.querySelector('#play').click()")
    time.sleep(1.0)
    browser.eval("document.querySelector('#play').click()")
    played = browser.eval(STATE_JS)
    assert 0.3 < played["t"] < 3.0, played["t"]  # ~1 s at 1x (a loaded machine renders fewer frames)
    assert played["vehicle"] != moved["vehicle"]
    assert browser.errors() == [], browser.errors()


# --- the README's screenshot -----------------------------------------------------------------------


def screenshot(bag: Path, png: Path, t: float | None = None) -> None:
    binary = chromium_binary()
    if binary is None:
        raise SystemExit("no Chromium binary")
    with tempfile.TemporaryDirectory() as tmp:
        page = Path(tmp) / "replay.html"
        proc = replay(bag, page)
        if proc.returncode:
            raise SystemExit(proc.stderr)
        b = Chromium(binary, width=1290, height=770)
        try:
            b.open(page.as_uri())
            if t is not None:
                b.eval(f"window.replay.seek({t})")
            b.screenshot(png)
            if b.errors():
                raise SystemExit(f"console errors: {b.errors()}")
        finally:
            b.close()
    print(f"{png} ({png.stat().st_size / 1024:.0f} kB)")


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--screenshot", nargs=2, metavar=("BAG", "PNG"), type=Path, required=True)
    ap.add_argument("--t", type=float)
    a = ap.parse_args()
    screenshot(a.screenshot[0], a.screenshot[1], a.t)
