#!/usr/bin/env python3
"""A bounded load on the real `edgevln serve` process: concurrent sessions stepping over the JSON
API and /eval_vln while another client drops connections mid-request (half a body, a whole
request never read, a connect-and-close). Every well-formed request must be answered 200, the
server must stay healthy with no session left behind, and its resident set after the warm-up
must grow by less than --rss-bound-mib. Prints the per-request latency p50/p95/p99/max and the
VmRSS start -> end; --out writes them as JSON."""
import argparse
import base64
import http.client
import io
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import threading
import time

from PIL import Image


def frame(seed, fmt):
    rng = random.Random(seed)
    image = Image.new("RGB", (160, 120))
    image.putdata([(rng.randrange(256), rng.randrange(256), rng.randrange(256))
                   for _ in range(160 * 120)])
    out = io.BytesIO()
    image.save(out, fmt)
    return out.getvalue()


def rss_kib(pid):
    with open(f"/proc/{pid}/status") as f:
        return int(re.search(r"VmRSS:\s+(\d+)", f.read()).group(1))


def percentile(values, p):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(p / 100 * (len(ordered) - 1))))]


class Load:
    def __init__(self, port, steps, episode_steps, seed):
        self.port, self.steps, self.episode_steps, self.seed = port, steps, episode_steps, seed
        self.latencies, self.failures, self.dropped = [], [], 0
        self.lock = threading.Lock()
        self.pngs = [base64.b64encode(frame(seed * 100 + i, "PNG")).decode() for i in range(8)]
        self.jpegs = [frame(seed * 100 + 50 + i, "JPEG") for i in range(8)]

    def request(self, connection, method, path, body=None, content_type="application/json"):
        headers = {"Content-Type": content_type} if body is not None else {}
        start = time.monotonic()
        connection.request(method, path, body=body, headers=headers)
        reply = connection.getresponse()
        data = reply.read()
        return reply.status, data, time.monotonic() - start

    def record(self, what, status, seconds, timed=True):
        with self.lock:
            if status != 200 and status != 201:
                self.failures.append(f"{what}: HTTP {status}")
            elif timed:
                self.latencies.append(seconds)

    # A session is one episode: memory grows within an episode (about 5 KB a step), so
    # flatness is measured across episodes.
    def json_session(self, index, barrier):
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        barrier.wait()
        session = None
        for step in range(self.steps):
            if step % self.episode_steps == 0:
                if session:
                    status, _, _ = self.request(connection, "DELETE", f"/v1/sessions/{session}")
                    self.record("delete", status, 0, timed=False)
                status, body, _ = self.request(
                    connection, "POST", "/v1/sessions",
                    json.dumps({"instruction": f"Walk to room {index}, episode {step}."}))
                self.record("create", status, 0, timed=False)
                session = json.loads(body)["session"]
            status, _, seconds = self.request(
                connection, "POST", f"/v1/sessions/{session}/step",
                json.dumps({"rgb": self.pngs[(index + step) % len(self.pngs)]}))
            self.record(f"session {index} step {step}", status, seconds)
        status, _, _ = self.request(connection, "DELETE", f"/v1/sessions/{session}")
        self.record("delete", status, 0, timed=False)

    def eval_vln(self, barrier):
        connection = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
        barrier.wait()
        boundary = "loadboundary"
        for step in range(self.steps):
            # One request advances a chunk (4 steps): an episode is episode_steps / 4 requests.
            reset = "true" if step % max(1, self.episode_steps // 4) == 0 else "false"
            body = (f"--{boundary}\r\nContent-Disposition: form-data; name=\"image\"; "
                    f"filename=\"rgb_image\"\r\nContent-Type: image/jpg\r\n\r\n").encode()
            body += self.jpegs[step % len(self.jpegs)]
            body += (f"\r\n--{boundary}\r\nContent-Disposition: form-data; name=\"json\"\r\n\r\n"
                     f"{{\"reset\": {reset}}}\r\n--{boundary}--\r\n").encode()
            status, _, seconds = self.request(connection, "POST", "/eval_vln", body,
                                              f"multipart/form-data; boundary={boundary}")
            self.record(f"eval_vln step {step}", status, seconds)
        status, _, _ = self.request(connection, "DELETE", "/v1/sessions/eval_vln")
        self.record("delete eval_vln", status, 0, timed=False)

    def dropper(self, stop):
        rng = random.Random(self.seed)
        body = json.dumps({"rgb": self.pngs[0]}).encode()
        while not stop.is_set():
            kind = rng.randrange(3)
            with socket.create_connection(("127.0.0.1", self.port), timeout=10) as s:
                if kind < 2:
                    head = (f"POST /v1/sessions/none/step HTTP/1.1\r\nHost: robot\r\n"
                            f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n")
                    cut = len(body) // 2 if kind == 0 else len(body)
                    s.sendall(head.encode() + body[:cut])
            with self.lock:
                self.dropped += 1
            time.sleep(0.01)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--edgevln", required=True)
    ap.add_argument("--model-dir", required=True, help="llm.gguf and vision.gguf")
    ap.add_argument("--sessions", type=int, default=3, help="JSON-API sessions (+1 /eval_vln)")
    ap.add_argument("--steps", type=int, default=60, help="requests per session after warm-up")
    ap.add_argument("--warmup-steps", type=int, default=20)
    ap.add_argument("--episode-steps", type=int, default=40,
                    help="requests per /v1 session before it is deleted and a new one made")
    ap.add_argument("--rss-bound-mib", type=float, default=32,
                    help="allowed VmRSS growth after the warm-up; 0 = report only")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="write the figures here as JSON")
    args = ap.parse_args()

    server = subprocess.Popen(
        [args.edgevln, "serve", "--model", os.path.join(args.model_dir, "llm.gguf"), "--vision",
         os.path.join(args.model_dir, "vision.gguf"), "--port", "0", "--threads",
         str(args.threads), "--instruction", "Walk ahead.", "--read-timeout", "2",
         "--max-sessions", str(args.sessions + 1), "--queue-timeout", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    banner = server.stdout.readline().decode()
    port = int(re.search(r"127\.0\.0\.1:(\d+)", banner).group(1))
    drain = threading.Thread(target=lambda: server.stdout.read(), daemon=True)
    drain.start()

    def run_round(steps, drop):
        load = Load(port, steps, args.episode_steps, args.seed)
        barrier = threading.Barrier(args.sessions + 1)
        threads = [threading.Thread(target=load.json_session, args=(i, barrier))
                   for i in range(args.sessions)]
        threads.append(threading.Thread(target=load.eval_vln, args=(barrier,)))
        stop = threading.Event()
        dropper = threading.Thread(target=load.dropper, args=(stop,)) if drop else None
        start = time.monotonic()
        for t in threads + ([dropper] if dropper else []):
            t.start()
        for t in threads:
            t.join()
        stop.set()
        if dropper:
            dropper.join()
        return load, time.monotonic() - start

    # The warm-up runs whole episodes, so the measured round starts with the allocator's pools
    # already at an episode's size.
    warm, _ = run_round(max(args.warmup_steps, args.episode_steps), drop=True)
    rss_start = rss_kib(server.pid)
    load, wall = run_round(args.steps, drop=True)
    time.sleep(2.5)  # the read timeout, so half-sent requests are dropped before the reading
    rss_end = rss_kib(server.pid)
    health = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    health.request("GET", "/health")
    health_reply = health.getresponse()
    health_body = json.loads(health_reply.read())
    server.send_signal(signal.SIGTERM)
    exit_status = server.wait(timeout=60)

    ms = [s * 1000 for s in load.latencies]
    figures = {
        "sessions": args.sessions + 1, "requests": len(ms), "dropped_connections": load.dropped,
        "wall_s": round(wall, 2), "p50_ms": round(percentile(ms, 50), 1),
        "p95_ms": round(percentile(ms, 95), 1), "p99_ms": round(percentile(ms, 99), 1),
        "max_ms": round(max(ms), 1), "rss_start_mib": round(rss_start / 1024, 1),
        "rss_end_mib": round(rss_end / 1024, 1),
        "rss_growth_mib": round((rss_end - rss_start) / 1024, 1)}
    print(f"serve load: {figures['sessions']} sessions, {figures['requests']} requests in "
          f"{figures['wall_s']} s beside {load.dropped} dropped connections: p50 "
          f"{figures['p50_ms']} ms, p95 {figures['p95_ms']}, p99 {figures['p99_ms']}, max "
          f"{figures['max_ms']}; VmRSS {figures['rss_start_mib']} -> {figures['rss_end_mib']} MiB "
          f"({figures['rss_growth_mib']:+} MiB)")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(figures, f, indent=1)
    problems = warm.failures + load.failures
    if health_reply.status != 200 or health_body.get("sessions") != 0:
        problems.append(f"/health after the load: {health_reply.status} {health_body}")
    if exit_status != 0:
        problems.append(f"serve exited {exit_status} on SIGTERM")
    if args.rss_bound_mib > 0 and figures["rss_growth_mib"] > args.rss_bound_mib:
        problems.append(f"VmRSS grew {figures['rss_growth_mib']} MiB, more than "
                        f"{args.rss_bound_mib}")
    for p in problems[:20]:
        print("FAIL " + p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
