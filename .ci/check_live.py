#!/usr/bin/env python3
"""Checks `handover live`'s page in headless Chromium (standard library only).

    check_live.py BINARY [--screenshot OUT.png]

Starts `BINARY live --port 0`, opens the page it prints in headless Chromium driven over the
DevTools protocol (--remote-debugging-pipe: NUL-separated JSON on file descriptors 3 and 4), and
checks, in real time:
- the scene is drawn: the object's polygon and the four tips have positions, the root has a time;
- the simulated time advances at the page's pace (1x): over about 3 s of wall-clock time the
  scene's data-t grows by 0.7 to 1.3 times the wall-clock time that passed;
- the person's keys reach the simulation: after C (skip to the receiver's contact) and ArrowUp
  presses, the receiver's load reading shows the load taken;
- no script error, and a screenshot that is not blank and shows the giver's blue, the receiver's
  red and the object's grey (check_report.py's check_scene_pixels);
- Ctrl-C (SIGINT) stops the server with exit 0.
"""

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import check_report  # noqa: E402  (FLAGS, chromium(), check_scene_pixels())


class DevTools:
    """Chromium's DevTools protocol over --remote-debugging-pipe."""

    def __init__(self, url, profile):
        r_chrome, w_ours = os.pipe()
        r_ours, w_chrome = os.pipe()
        # Chromium reads commands on fd 3 and writes replies on fd 4 (moved there through
        # fresh descriptors, whatever numbers the pipes have here; the others are closed after).
        def fds():
            a, b = os.dup(r_chrome), os.dup(w_chrome)
            os.dup2(a, 3)
            os.dup2(b, 4)
        self.proc = subprocess.Popen(
            [check_report.chromium(), *check_report.FLAGS, f"--user-data-dir={profile}",
             "--remote-debugging-pipe", "--window-size=1200,900", "about:blank"],
            preexec_fn=fds, pass_fds=(3, 4),
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        os.close(r_chrome)
        os.close(w_chrome)
        self.w, self.r = w_ours, r_ours
        self.buf, self.next_id, self.events = b"", 0, []
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        self.call("Runtime.enable", session=True)
        self.call("Page.enable", session=True)
        self.call("Page.navigate", {"url": url}, session=True)

    def call(self, method, params=None, session=False):
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = self.session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self.read()
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    sys.exit(f"DevTools {method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def read(self):
        while b"\0" not in self.buf:
            chunk = os.read(self.r, 1 << 20)
            if not chunk:
                sys.exit("chromium closed the DevTools pipe: " + self.proc.stderr.read().decode(errors="replace")[-2000:])
            self.buf += chunk
        line, self.buf = self.buf.split(b"\0", 1)
        return json.loads(line)

    def evaluate(self, expression):
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True}, session=True)
        if "exceptionDetails" in r:
            sys.exit(f"{expression}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def script_errors(self):
        errors = []
        for e in self.events:
            if e.get("method") == "Runtime.exceptionThrown":
                errors.append(e["params"]["exceptionDetails"].get("text", "") + " " +
                              json.dumps(e["params"]["exceptionDetails"].get("exception", {}).get("description", "")))
        return errors

    def close(self):
        try:
            self.call("Browser.close")
        except SystemExit:
            pass
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


SCENE = """(function () {
  var s = document.getElementById('scene'), o = document.getElementById('object');
  if (!s || !document.getElementById('receiver-load')) return null;
  var tips = [1, 2, 3, 4].map(function (i) { var t = document.getElementById('tip-' + i); return t && t.getAttribute('data-x'); });
  return { t: s.getAttribute('data-t'), states: s.getAttribute('data-states'),
           points: o && o.getAttribute('points'), tips: tips,
           load: document.getElementById('receiver-load').textContent,
           outcome: document.getElementById('outcome').getAttribute('data-outcome'),
           giver: document.getElementById('giver-phase').textContent,
           status: document.getElementById('status').textContent };
})()"""


def wait_for(dev, predicate, what, timeout=20):
    deadline = time.time() + timeout
    while time.time() < deadline:
        s = dev.evaluate(SCENE)
        if s is not None and predicate(s):
            return s
        time.sleep(0.1)
    sys.exit(f"the page never showed {what}: {s}")


def key(dev, name, times=1):
    for _ in range(times):
        dev.evaluate(f"document.dispatchEvent(new KeyboardEvent('keydown', {{key: {json.dumps(name)}, bubbles: true}}))")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("binary")
    ap.add_argument("--screenshot", default=None)
    a = ap.parse_args()
    server = subprocess.Popen([a.binary, "live", "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = server.stdout.readline()
    m = re.search(r"http://127\.0\.0\.1:\d+/", line)
    if not m:
        server.kill()
        sys.exit(f"no address in {line!r}: {server.stderr.read()}")
    url = m.group(0)
    print(f"handover live serves {url}", flush=True)
    profile = tempfile.mkdtemp(prefix="live-chromium-")
    dev = DevTools(url, profile)
    try:
        first = wait_for(dev, lambda s: s["t"] is not None and s["points"] and all(s["tips"]), "the scene drawn")
        wall0, t0 = time.time(), float(first["t"])
        time.sleep(3.0)
        later = dev.evaluate(SCENE)
        wall = time.time() - wall0
        advanced = float(later["t"]) - t0
        ratio = advanced / wall
        if not 0.7 <= ratio <= 1.3:
            sys.exit(f"simulated time advanced {advanced:.3f} s in {wall:.3f} s of wall-clock time (x{ratio:.2f}), expected about 1x")
        print(f"scene drawn (object at {first['points'][:40]}...); simulated time {t0:.3f} -> {float(later['t']):.3f} s "
              f"in {wall:.3f} s of wall-clock time (x{ratio:.2f}), {later['states']} states")
        # The person: skip to the contact, then take 0.03 kg with the up-arrow key (0.005 kg a press).
        key(dev, "c")
        wait_for(dev, lambda s: float(s["t"]) >= 5.5, "the receiver's contact")
        key(dev, "ArrowUp", 6)
        s = wait_for(dev, lambda s: s["load"].startswith("0.03"), "the receiver's load of 0.03 kg")
        print(f"after C and 6 x ArrowUp: t = {float(s['t']):.3f} s, the receiver's load {s['load']}")
        # The transfer by hand: from t_start, Shift+ArrowUp (0.02 kg) and 4 x ArrowRight (1 N of
        # grip) every 0.1 s up to 0.11 kg and 4.5 N;
        # once the giver lets go, back to the object's 0.08 kg; the outcome at the end.
        wait_for(dev, lambda s: float(s["t"]) >= 6.5, "the start of the transfer")
        for _ in range(4):
            dev.evaluate("document.dispatchEvent(new KeyboardEvent('keydown', {key: 'ArrowUp', shiftKey: true, bubbles: true}))")
            key(dev, "ArrowRight", 4)  # 1 N more grip with each 0.02 kg, as Algorithm 2's 50 m/s^2
            time.sleep(0.1)
        s = wait_for(dev, lambda s: s["giver"] == "open", "the giver's release")
        print(f"the giver let go by t = {float(s['t']):.3f} s with the receiver's load at {s['load']}")
        key(dev, "ArrowDown", 6)
        s = wait_for(dev, lambda s: s["outcome"], "an outcome", timeout=30)
        if s["outcome"] != "handed_over" or "refused" in s["status"]:
            sys.exit(f"the try by hand ended {s}")
        print(f"outcome on the page: {s['outcome']} at t = {float(s['t']):.3f} s")
        shot = a.screenshot or os.path.join(profile, "live.png")
        import base64
        png = base64.b64decode(dev.call("Page.captureScreenshot", {"format": "png"}, session=True)["data"])
        with open(shot, "wb") as f:
            f.write(png)
        check_report.check_scene_pixels(shot, has_receiver=True)
        errors = dev.script_errors()
        if errors:
            sys.exit("script errors on the page:\n" + "\n".join(errors))
    finally:
        dev.close()
        shutil.rmtree(profile, ignore_errors=True)
        server.send_signal(signal.SIGINT)
        try:
            code = server.wait(timeout=20)
        except subprocess.TimeoutExpired:
            server.kill()
            sys.exit("handover live did not stop on SIGINT")
    rest = server.stdout.read()
    if code != 0 or "stopped" not in rest:
        sys.exit(f"handover live exited {code} on SIGINT: {rest} {server.stderr.read()}")
    print("handover live stopped on SIGINT (exit 0)")


if __name__ == "__main__":
    main()
