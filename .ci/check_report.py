#!/usr/bin/env python3
"""Checks report.html pages in headless Chromium (standard library only).

    check_report.py RUN_DIR [--sweep SWEEP_DIR] [--screenshots OUT_DIR] [--at T ...]

For a run's report:
- no `http:` or `https:` anywhere in the file (it needs no network);
- at each instant (report.html#t=T, the DOM dumped after the scripts ran), the scene's root
  `data-t`, the object's `data-x`, `data-y`, `data-theta` and the tips' `data-x`, `data-y` equal
  trajectory.csv's row at T to the precision the page writes (9 decimals: 0.5e-9 m, rad, s);
- a screenshot is not blank (variance of the grey levels) and shows the scene: the giver's blue,
  the receiver's red (when there is one) and the object's grey are among its pixels;
- the object is drawn as its polygon (the page's geometry `vertices`, the scenario's outline) at
  the shown pose: the points of #object are the vertices moved by #object's pose and mapped by
  the scene's data-bounds and data-px-per-metre, and in a screenshot of the scene (the object in a
  colour of its own) every pixel of the object lies inside that polygon (2 px margin) and the
  object's pixels cover most of it.
For a sweep's report: every row of results.csv is a row of the page's results table.
"""

import argparse
import csv
import html.parser
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import zlib

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# The page writes times, poses and tip centres with 9 decimals.
TOLERANCE = 0.5e-9 * (1 + 1e-6) + 1e-15


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    sys.exit("no chromium on PATH")


def browse(args, url):
    """Runs headless Chromium on `url`; fails on any script error the page's console reports."""
    with tempfile.TemporaryDirectory() as profile:
        cmd = [chromium(), *FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0", *args, url]
        done = subprocess.run(cmd, capture_output=True, timeout=120)
    err = done.stderr.decode(errors="replace")
    if done.returncode != 0:
        sys.exit(f"chromium failed ({done.returncode}): {err[-2000:]}")
    console = [l for l in err.splitlines() if ":CONSOLE" in l and ("Uncaught" in l or "Error" in l)]
    if console:
        sys.exit(f"{url}: script errors:\n" + "\n".join(console))
    return done.stdout.decode()


def dump_dom(page, t=None):
    url = "file://" + os.path.abspath(page) + ("" if t is None else f"#t={t}")
    return browse(["--virtual-time-budget=5000", "--dump-dom"], url)


class Elements(html.parser.HTMLParser):
    """The attributes of every element with an id, and the rows of tables."""

    def __init__(self):
        super().__init__()
        self.by_id = {}
        self.rows = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.by_id[a["id"]] = a
        if tag == "tr" and "result-row" in (a.get("class") or ""):
            self.rows.append(a)


def parse(dom):
    p = Elements()
    p.feed(dom)
    return p


def trajectory(run_dir):
    with open(os.path.join(run_dir, "trajectory.csv"), newline="") as f:
        return list(csv.DictReader(f))


def check_no_network(page):
    text = open(page, encoding="utf-8").read()
    hits = [m.start() for m in re.finditer(r"(?i)https?:", text)]
    if hits:
        k = hits[0]
        sys.exit(f"{page}: {len(hits)} http(s): references, the first: {text[max(0, k - 60):k + 60]!r}")
    print(f"{page}: no http: or https: references ({len(text)} bytes)")


def check_instants(run_dir, instants):
    page = os.path.join(run_dir, "report.html")
    rows = trajectory(run_dir)
    times = [float(r["t [s]"]) for r in rows]
    for t in instants:
        k = min(range(len(times)), key=lambda j: abs(times[j] - t))
        if abs(times[k] - t) > 1e-9:
            sys.exit(f"{run_dir}/trajectory.csv has no row at t = {t}")
        row = rows[k]
        e = parse(dump_dom(page, t)).by_id
        pairs = [
            ("scene", "data-t", "t [s]"),
            ("object", "data-x", "object_x [m]"),
            ("object", "data-y", "object_y [m]"),
            ("object", "data-theta", "object_theta [rad]"),
        ]
        for i in range(1, 5):
            pairs += [(f"tip-{i}", "data-x", f"tip_x_{i} [m]"), (f"tip-{i}", "data-y", f"tip_y_{i} [m]")]
        worst = 0.0
        for element, attribute, column in pairs:
            if element not in e or attribute not in e[element]:
                sys.exit(f"{page}#t={t}: no {attribute} on #{element}")
            shown = float(e[element][attribute])
            written = float(row[column])
            error = abs(shown - written)
            worst = max(worst, error)
            if error > TOLERANCE:
                sys.exit(
                    f"{page}#t={t}: #{element} {attribute} = {shown!r}, trajectory.csv {column} = {written!r} "
                    f"(difference {error:.3e} > {TOLERANCE:.3e})"
                )
        print(f"{page}#t={t}: object pose and 4 tip centres match trajectory.csv (largest difference {worst:.2e})")


# Appended to a copy of the page: uses the controls as a reader would and leaves what the scene
# showed after each step in the body's data-check attribute.
DRIVER = """
<script>
(function () {
  var scene = document.getElementById('scene'), out = {};
  function t() { return parseFloat(scene.getAttribute('data-t')); }
  out.start = t();
  document.getElementById('next-event').click(); out.next_event = t();
  document.getElementById('prev-event').click(); out.prev_event = t();
  document.getElementById('next-frame').click(); out.next_frame = t();
  var items = document.querySelectorAll('#events li');
  out.events_listed = items.length;
  items[items.length - 1].click(); out.last_event = t();
  out.hash = location.hash;
  var slider = document.getElementById('slider');
  slider.value = '0'; slider.dispatchEvent(new Event('input')); out.slider_start = t();
  out.plots = document.querySelectorAll('#plots .plot').length;
  document.body.setAttribute('data-check', JSON.stringify(out));
})();
</script>
"""


def check_controls(run_dir, start):
    """Event stepping, the event list, the frame step, the slider and the address."""
    page = os.path.join(run_dir, "report.html")
    with open(os.path.join(run_dir, "events.csv"), newline="") as f:
        events = [float(r["t [s]"]) for r in csv.DictReader(f)]
    with tempfile.TemporaryDirectory() as d:
        copy = os.path.join(d, "report.html")
        text = open(page, encoding="utf-8").read()
        with open(copy, "w", encoding="utf-8") as f:
            f.write(text.replace("</body>", DRIVER + "</body>"))
        dom = dump_dom(copy, start)
    m = re.search(r'data-check="([^"]*)"', dom)
    if not m:
        sys.exit(f"{page}: the controls did not run")
    got = json.loads(html.unescape(m.group(1)))
    after = min(t for t in events if t > start + 1e-9)
    before = max(t for t in events if t < after - 1e-9)
    expect = {
        "start": start,
        "next_event": after,
        "prev_event": before,
        "last_event": events[-1],
        "slider_start": 0.0,
    }
    for key, value in expect.items():
        if abs(got[key] - value) > 1e-9 * (1 + 1e-6):
            sys.exit(f"{page}#t={start}: {key} showed t = {got[key]}, expected {value} ({got})")
    if not got["next_frame"] > got["prev_event"]:
        sys.exit(f"{page}: the next frame after {got['prev_event']} is {got['next_frame']}")
    if got["events_listed"] != len(events):
        sys.exit(f"{page}: {got['events_listed']} events listed, events.csv has {len(events)}")
    if abs(float(got["hash"].split("=")[1]) - events[-1]) > 0.5e-9 * (1 + 1e-6):
        sys.exit(f"{page}: the address {got['hash']} does not follow the shown instant {events[-1]}")
    if got["plots"] != 6:
        sys.exit(f"{page}: {got['plots']} plots, expected 6")
    print(f"{page}: controls: from t = {start} the next event {after}, the previous {before}, "
          f"the last in the list {events[-1]}, the address {got['hash']}, {got['plots']} plots")


def png_pixels(path):
    """Width, height and the RGB rows of an 8-bit RGB or RGBA PNG."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        sys.exit(f"{path}: not a PNG")
    pos, idat, width = 8, b"", None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, depth, color = struct.unpack(">IIBB", body[:10])
            if depth != 8 or color not in (2, 6):
                sys.exit(f"{path}: unsupported PNG (depth {depth}, colour type {color})")
            channels = 3 if color == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, previous = [], bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = line[x - channels] if x >= channels else 0
            b = previous[x]
            c = previous[x - channels] if x >= channels else 0
            if f == 1:
                line[x] = (line[x] + a) & 255
            elif f == 2:
                line[x] = (line[x] + b) & 255
            elif f == 3:
                line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        previous = line
    return width, height, channels, rows


def check_screenshot(run_dir, t, out_dir, has_receiver):
    page = os.path.join(run_dir, "report.html")
    shot = os.path.join(out_dir, f"{os.path.basename(os.path.normpath(run_dir))}-t{t}.png")
    browse(["--window-size=1400,1250", "--virtual-time-budget=5000", f"--screenshot={shot}"],
           "file://" + os.path.abspath(page) + f"#t={t}")
    check_scene_pixels(shot, has_receiver)


def check_scene_pixels(shot, has_receiver):
    """A screenshot is not blank and shows the scene's colours."""
    width, height, channels, rows = png_pixels(shot)
    n, total, squares = 0, 0.0, 0.0
    colours = {"giver blue": 0, "receiver red": 0, "object grey": 0}
    targets = {"giver blue": (31, 119, 180), "receiver red": (214, 39, 40), "object grey": (201, 201, 201)}
    for y in range(0, height, 2):
        line = rows[y]
        for x in range(0, width * channels, 2 * channels):
            r, g, b = line[x], line[x + 1], line[x + 2]
            grey = 0.299 * r + 0.587 * g + 0.114 * b
            n += 1
            total += grey
            squares += grey * grey
            for name, (tr, tg, tb) in targets.items():
                if abs(r - tr) + abs(g - tg) + abs(b - tb) < 40:
                    colours[name] += 1
    mean = total / n
    variance = squares / n - mean * mean
    if variance < 100:
        sys.exit(f"{shot}: looks blank (grey-level variance {variance:.1f})")
    wanted = ["giver blue", "object grey"] + (["receiver red"] if has_receiver else [])
    missing = [c for c in wanted if colours[c] < 200]
    if missing:
        sys.exit(f"{shot}: the scene is not there (too few pixels of {', '.join(missing)}: {colours})")
    print(f"{shot}: {width}x{height}, grey-level variance {variance:.0f}, scene pixels {colours}")


# Appended to a copy of the page: the scene at the window's top left, one pixel per unit of its
# viewBox and above the rest of the page, the object filled with a colour nothing else has (so
# that the screenshot's pixels of that colour are the object's and a point (x, y) of the scene is
# the pixel (x, y)).
OUTLINE_DRIVER = """
<style>#object { fill: #ff00ff; fill-opacity: 1; }</style>
<script>
(function () {
  var svg = document.getElementById('scene'), box = svg.viewBox.baseVal;
  svg.style.position = 'fixed'; svg.style.left = '0'; svg.style.top = '0'; svg.style.zIndex = '1000';
  svg.style.width = box.width + 'px'; svg.style.height = box.height + 'px';
  svg.style.maxWidth = 'none'; svg.style.border = 'none'; svg.style.margin = '0'; svg.style.padding = '0';
  document.body.setAttribute('data-viewbox', [box.width, box.height].join(' '));
})();
</script>
"""
OUTLINE_COLOUR = (255, 0, 255)
OUTLINE_WINDOW = (1600, 1400)


def run_data(page):
    text = open(page, encoding="utf-8").read()
    m = re.search(r'<script id="run-data" type="application/json">(.*?)</script>', text, re.S)
    if not m:
        sys.exit(f"{page}: no run data")
    return json.loads(m.group(1))


def inside(polygon, x, y, margin):
    """Whether (x, y) is inside the convex `polygon` (either winding) or within `margin` of it."""
    n = len(polygon)
    area = sum(polygon[k][0] * polygon[(k + 1) % n][1] - polygon[(k + 1) % n][0] * polygon[k][1] for k in range(n))
    sign = 1.0 if area > 0 else -1.0
    for k in range(n):
        (ax, ay), (bx, by) = polygon[k], polygon[(k + 1) % n]
        length = ((bx - ax) ** 2 + (by - ay) ** 2) ** 0.5
        if sign * ((bx - ax) * (y - ay) - (by - ay) * (x - ax)) / length < -margin:
            return False
    return True


def check_outline(run_dir, t, out_dir):
    """The object drawn as the scenario's polygon at the shown pose, in the DOM and in pixels."""
    page = os.path.join(run_dir, "report.html")
    vertices = run_data(page)["geometry"]["vertices"]
    with tempfile.TemporaryDirectory() as d:
        copy = os.path.join(d, "report.html")
        text = open(page, encoding="utf-8").read()
        with open(copy, "w", encoding="utf-8") as f:
            f.write(text.replace("</body>", OUTLINE_DRIVER + "</body>"))
        url = "file://" + os.path.abspath(copy) + f"#t={t}"
        window = f"--window-size={OUTLINE_WINDOW[0]},{OUTLINE_WINDOW[1]}"
        dom = browse([window, "--virtual-time-budget=5000", "--dump-dom"], url)
        shot = os.path.join(out_dir, f"{os.path.basename(os.path.normpath(run_dir))}-outline-t{t}.png")
        browse([window, "--virtual-time-budget=5000", f"--screenshot={shot}"], url)
    e = parse(dom).by_id
    m = re.search(r'data-viewbox="([^"]*)"', dom)
    if not m or "object" not in e or "scene" not in e:
        sys.exit(f"{page}#t={t}: the object's outline was not drawn")
    view = [float(v) for v in m.group(1).split()]
    if view[0] > OUTLINE_WINDOW[0] or view[1] > OUTLINE_WINDOW[1]:
        sys.exit(f"{page}: the scene ({view[0]:.0f}x{view[1]:.0f} px) does not fit the window {OUTLINE_WINDOW}")
    b = [float(v) for v in e["scene"]["data-bounds"].split()]
    k = float(e["scene"]["data-px-per-metre"])
    x, y, theta = (float(e["object"][a]) for a in ("data-x", "data-y", "data-theta"))
    c, s = math.cos(theta), math.sin(theta)
    drawn = [[float(v) for v in p.split(",")] for p in e["object"]["points"].split()]
    if len(drawn) != len(vertices):
        sys.exit(f"{page}#t={t}: #object has {len(drawn)} points, the geometry {len(vertices)} vertices")
    polygon, worst = [], 0.0
    for (px, py), (vx, vy) in zip(drawn, vertices):
        wx, wy = x + c * vx - s * vy, y + s * vx + c * vy
        polygon.append(((wx - b[0]) * k, (b[3] - wy) * k))
        worst = max(worst, abs(px - polygon[-1][0]), abs(py - polygon[-1][1]))
    # The points are written to 0.01 px, the pose to 1e-9.
    if worst > 0.005 + 4e-9 * k + 1e-9:
        sys.exit(f"{page}#t={t}: #object's points are {worst:.3g} px from the polygon at the shown pose")
    width, height, channels, rows = png_pixels(shot)
    outside, filled = 0, 0
    for py in range(min(height, int(view[1]))):
        line = rows[py]
        for px in range(min(width, int(view[0]))):
            r, g, bl = line[px * channels:px * channels + 3]
            if abs(r - OUTLINE_COLOUR[0]) + abs(g - OUTLINE_COLOUR[1]) + abs(bl - OUTLINE_COLOUR[2]) < 40:
                if inside(polygon, px + 0.5, py + 0.5, 2.0):
                    filled += 1
                else:
                    outside += 1
    n = len(polygon)
    area = abs(sum(polygon[j][0] * polygon[(j + 1) % n][1] - polygon[(j + 1) % n][0] * polygon[j][1] for j in range(n))) / 2
    if outside > 0 or filled < 0.5 * area:
        sys.exit(f"{shot}: {outside} pixels of the object outside its polygon, {filled} inside "
                 f"(polygon area {area:.0f} px)")
    print(f"{page}#t={t}: the object is its {n}-vertex polygon at the shown pose (points within {worst:.1e} px); "
          f"{filled} of its pixels inside it (area {area:.0f} px), none outside")


def check_sweep(sweep_dir):
    page = os.path.join(sweep_dir, "report.html")
    check_no_network(page)
    with open(os.path.join(sweep_dir, "results.csv"), newline="") as f:
        samples = [r["sample"] for r in csv.DictReader(f)]
    shown = [r.get("data-sample") for r in parse(dump_dom(page)).rows]
    if sorted(shown, key=int) != sorted(samples, key=int):
        sys.exit(f"{page}: the results table lists samples {shown}, results.csv {samples}")
    print(f"{page}: the results table lists all {len(samples)} rows of results.csv")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--sweep")
    ap.add_argument("--screenshots", default=None)
    ap.add_argument("--at", type=float, nargs="*", default=[1.0, 6.8, 7.05, 9.0, 11.99])
    ap.add_argument("--shots", type=float, nargs="*", default=None,
                    help="instants of the screenshots [default: before the transfer, the giver's release, the end]")
    a = ap.parse_args()
    page = os.path.join(a.run_dir, "report.html")
    check_no_network(page)
    check_instants(a.run_dir, a.at)
    check_controls(a.run_dir, 6.0)
    out = a.screenshots or tempfile.mkdtemp(prefix="report-shots-")
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(a.run_dir, "summary.json")) as f:
        summary = json.load(f)
    has_receiver = summary["scenario"]["receiver"]["behaviour"] != "none"
    shots = a.shots
    if shots is None:
        start = summary.get("transfer_start_time")
        shots = [round(start - 0.5, 3) if start is not None else 0.0]
        if summary.get("giver_release_time") is not None:
            shots.append(summary["giver_release_time"])
        shots.append(summary["end_time"])
    for t in shots:
        check_screenshot(a.run_dir, t, out, has_receiver)
    check_outline(a.run_dir, shots[len(shots) // 2], out)
    if a.sweep:
        check_sweep(a.sweep)


if __name__ == "__main__":
    main()
