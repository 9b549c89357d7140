#!/usr/bin/env python3
"""A bounded load test of `gestus serve`, over the loopback interface only.

Starts `gestus serve` (or uses one already listening on 127.0.0.1 with --port), connects
--clients clients, and has each submit one block every 1/--rate seconds to a character of
its own for --seconds seconds (a nod; every fifth block a gesture), then waits for every
block to end. With --documents N, N more clients each submit one document of 1 000
APPENDed blocks at the start. Prints one JSON object: the clients, the blocks submitted
and the rate achieved, the latency from a block's submission to its `:start` feedback
(p50, p99, max), blocks that did not end or were refused (behaviours cut short by a later block counted apart), the server's frame thread over
the run (its `stats`: frame intervals, work and CPU time per frame), and the server's
resident memory (VmRSS, idle and peak) where /proc tells.

    cargo build --release
    python3 tests/load/server_load.py --gestus target/release/gestus --clients 100 --seconds 10
"""

import argparse
import asyncio
import json
import os
import platform
import resource
import struct
import subprocess
import sys
import time

NS = "http://www.bml-initiative.org/bml/bml-1.0"
MAX_CLIENTS = 2000
MAX_SECONDS = 300
# How long after the last submission blocks may take to end (they last under a second).
DRAIN_SECONDS = 30


def message(request):
    body = b"J" + json.dumps(request).encode()
    return struct.pack(">I", len(body)) + body


async def recv(reader):
    (length,) = struct.unpack(">I", await reader.readexactly(4))
    body = await reader.readexactly(length)
    return chr(body[0]), body[1:]


def block(client, n):
    bid = f"c{client}b{n}"
    if n % 5 == 4:
        behaviour = '<gesture id="g" lexeme="BEAT" start="0"/>'
    else:
        behaviour = '<head id="h" lexeme="NOD" start="0" end="0.6"/>'
    return bid, f'<bml xmlns="{NS}" id="{bid}" composition="MERGE">{behaviour}</bml>'


class Stats:
    def __init__(self):
        self.submitted = {}  # block id -> submit time
        self.latency = []  # seconds, submission to :start
        self.ended = set()
        self.refused = []
        # Behaviours cut short by a later block's on the same part: told, not refused.
        self.cut_short = 0

    def warned(self, fb):
        if "cut short" in fb.get("text", ""):
            self.cut_short += 1
        else:
            self.refused.append(fb.get("text"))


async def connect(args, token):
    """A connection past its welcome and hello; None if the server refused it."""
    reader, writer = await asyncio.open_connection(args.host, args.port)
    kind, payload = await recv(reader)
    if kind != "I":
        writer.close()
        return None, payload
    hello = {"op": "hello", "feedback": "json"}
    if token:
        hello["token"] = token
    writer.write(message(hello))
    return (reader, writer), None


async def request(conn, req, kind):
    """Sends `req` and returns the next info of `kind`."""
    reader, writer = conn
    writer.write(message(req))
    while True:
        t, payload = await recv(reader)
        if t == "I":
            info = json.loads(payload)
            if info.get("kind") == kind:
                return info


async def document(i, args, stats, token):
    """Submits one 1 000-block document and waits for its predictions."""
    conn, refused = await connect(args, token)
    if conn is None:
        stats.refused.append(refused.decode(errors="replace"))
        return
    reader, writer = conn
    xml = "<x>" + "".join(
        f'<bml xmlns="{NS}" id="d{i}b{n}" composition="APPEND"><head id="h" lexeme="NOD" start="0" end="0.4"/></bml>'
        for n in range(1000)) + "</x>"
    writer.write(message({"op": "bml", "xml": xml, "character": f"heavy{i}"}))
    predicted = 0
    while predicted < 1000:
        kind, payload = await recv(reader)
        if kind == "F":
            fb = json.loads(payload)
            predicted += fb.get("kind") == "prediction"
            if fb.get("kind") == "warning":
                stats.warned(fb)
                predicted += "cut short" not in fb.get("text", "")
    writer.close()


async def client(i, args, stats, token, deadline):
    conn, refused = await connect(args, token)
    if conn is None:
        stats.refused.append(refused.decode(errors="replace"))
        return
    reader, writer = conn
    character = f"load{i}"
    mine = set()

    async def read():
        while True:
            try:
                kind, payload = await recv(reader)
            except (asyncio.IncompleteReadError, ConnectionError):
                return
            if kind != "F":
                continue
            fb = json.loads(payload)
            fid = fb.get("id", "")
            if fb.get("kind") == "warning":
                stats.warned(fb)
            elif fb.get("kind") == "blockProgress":
                bid, _, sync = fid.rpartition(":")
                if sync == "start" and bid in stats.submitted:
                    stats.latency.append(time.monotonic() - stats.submitted[bid])
                elif sync == "end":
                    stats.ended.add(bid)
                    mine.discard(bid)

    reading = asyncio.ensure_future(read())
    period = 1.0 / args.rate
    # Clients start spread over one period, so submissions are spread too.
    await asyncio.sleep(period * i / args.clients)
    n = 0
    while time.monotonic() < deadline:
        bid, xml = block(i, n)
        n += 1
        mine.add(bid)
        stats.submitted[bid] = time.monotonic()
        writer.write(message({"op": "bml", "xml": xml, "character": character}))
        await writer.drain()
        await asyncio.sleep(period)
    drain_until = time.monotonic() + DRAIN_SECONDS
    while mine and time.monotonic() < drain_until and not reading.done():
        await asyncio.sleep(0.05)
    reading.cancel()
    writer.close()


def rss(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


async def sample_rss(pid, peak):
    while True:
        r = rss(pid) if pid else None
        if r:
            peak[0] = max(peak[0], r)
        await asyncio.sleep(0.05)


def percentile(values, q):
    if not values:
        return None
    v = sorted(values)
    return v[min(len(v) - 1, round((len(v) - 1) * q))]


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


async def run(args, pid):
    token = args.token or os.environ.get("GESTUS_TOKEN")
    stats = Stats()
    idle = rss(pid) if pid else None
    peak = [idle or 0]
    sampler = asyncio.ensure_future(sample_rss(pid, peak))
    watcher, _ = await connect(args, token)
    first = (await request(watcher, {"op": "ping", "token": "first"}, "pong"))["frame"]
    start = time.monotonic()
    deadline = start + args.seconds
    await asyncio.gather(
        *(client(i, args, stats, token, deadline) for i in range(args.clients)),
        *(document(i, args, stats, token) for i in range(args.documents)))
    frames = await request(watcher, {"op": "stats", "since": first}, "stats")
    sampler.cancel()
    submitted = len(stats.submitted)
    ms = lambda s: None if s is None else round(s * 1000, 2)
    return {
        "clients": args.clients,
        "seconds": args.seconds,
        "blocks": submitted,
        "blocks_per_second": round(submitted / args.seconds, 1),
        "start_latency_ms": {
            "p50": ms(percentile(stats.latency, 0.5)),
            "p99": ms(percentile(stats.latency, 0.99)),
            "max": ms(percentile(stats.latency, 1.0)),
        },
        "started": len(stats.latency),
        "not_ended": submitted - len(stats.ended & set(stats.submitted)),
        "refused": len(stats.refused),
        "refusals": stats.refused[:5],
        "cut_short": stats.cut_short,
        "documents": args.documents,
        "frames": {k: frames[k] for k in ("frames", "periodMs", "intervalMs", "workMs", "cpuMs")},
        "rss_mib": {"idle": idle and round(idle / 2**20, 1), "peak": peak[0] and round(peak[0] / 2**20, 1)},
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gestus", default="target/release/gestus", help="the binary to start")
    ap.add_argument("--port", type=int, help="use a server already on 127.0.0.1:PORT")
    ap.add_argument("--clients", type=int, default=100)
    ap.add_argument("--rate", type=float, default=2.0, help="blocks per second per client")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--documents", type=int, default=0,
                    help="1 000-block documents submitted at the start, one client each")
    ap.add_argument("--token", help="the server's token (default: GESTUS_TOKEN)")
    args = ap.parse_args()
    if not 1 <= args.clients <= MAX_CLIENTS or not 0 <= args.documents <= 20:
        sys.exit(f"--clients must lie in 1..={MAX_CLIENTS}, --documents in 0..=20")
    if not 0 < args.seconds <= MAX_SECONDS or not 0 < args.rate <= 100:
        sys.exit(f"--seconds must lie in (0, {MAX_SECONDS}], --rate in (0, 100]")
    args.host = "127.0.0.1"
    _, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
    server = None
    pid = None
    if args.port is None:
        cmd = [args.gestus, "serve", "--listen", "127.0.0.1:0", "--json"]
        cmd += ["--max-clients", str(args.clients + args.documents + 8)]
        if args.token:
            cmd += ["--token", args.token]
        server = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        line = json.loads(server.stdout.readline())
        args.port = int(line["listening"].rsplit(":", 1)[1])
        pid = server.pid
        time.sleep(0.5)
    try:
        summary = asyncio.run(run(args, pid))
    finally:
        if server:
            server.terminate()
            server.wait(timeout=10)
    json.dump(summary, sys.stdout)
    print()


if __name__ == "__main__":
    main()
