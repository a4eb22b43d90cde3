"""Web app benchmark: latency of POST /api/suggest (stroke JSON) on loopback.

The server runs in-process (uvicorn in a thread, 127.0.0.1, a free port). Rows: 200 sequential
requests from one client; the same under 4 concurrent clients (threads, 50 requests each);
for reference, the library call alone (``Suggester.suggest_strokes``) and building a GLB
from new parameters (and the same again, from the cache). Each request draws a slightly different vase
outline. Uses the shipped model of the rule set, or an untrained network of the default size
(compact backbone, 112 px input) where none is shipped, and says which.

Run:  .venv/bin/python benchmarks/web.py [--ruleset containers] [--requests 200] [--clients 4]
Target: p95 of suggest <= 150 ms on this machine. Writes benchmarks/results/web.json and web.md.
"""
from __future__ import annotations

import argparse
import http.client
import json
import os
import platform
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from shapefam.web.app import create_app
from shapefam.web.server import BackgroundServer

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
CANVAS = (512, 512)
TARGET_P95_MS = 150.0


def suggester_for(ruleset: str):
    """(suggester, 'shipped' | 'untrained')."""
    from shapefam.sketch2pm.suggest import Suggester, shipped_models
    from shapefam.web.untrained import untrained_suggester

    if ruleset in shipped_models():
        return Suggester.load(ruleset), "shipped"
    folder = tempfile.mkdtemp(prefix="shapefam-bench-")
    return untrained_suggester(ruleset, folder, image_size=112, hidden=(256,)), "untrained"


def vase_strokes(rng: np.random.Generator) -> list[list[list[float]]]:
    """A vase outline with a rim and a foot, jittered so no two requests are alike."""
    t = np.linspace(0, 1, 40)
    belly = 0.18 + 0.12 * np.sin(np.pi * (t * 0.9 + 0.05)) + rng.normal(0, 0.004, t.size)
    y = 0.12 + 0.76 * t
    left = np.stack([0.5 - belly, y], 1)
    right = np.stack([0.5 + belly, y], 1)
    rim = np.stack([np.linspace(left[0, 0], right[0, 0], 12), np.full(12, y[0])], 1)
    foot = np.stack([np.linspace(left[-1, 0], right[-1, 0], 12), np.full(12, y[-1])], 1)
    scale = np.array(CANVAS, float)
    return [np.clip(s * scale + rng.normal(0, 0.6, s.shape), 0, CANVAS[0]).round(1).tolist()
            for s in (left, right, rim, foot)]


def body(ruleset: str, rng) -> bytes:
    return json.dumps({"ruleset": ruleset, "strokes": vase_strokes(rng), "canvas": list(CANVAS),
                       "stroke_width": 4.0, "k": 3}).encode()


def post(conn: http.client.HTTPConnection, payload: bytes) -> tuple[float, dict]:
    t0 = time.perf_counter()
    conn.request("POST", "/api/suggest", body=payload, headers={"Content-Type": "application/json"})
    res = conn.getresponse()
    data = res.read()
    dt = (time.perf_counter() - t0) * 1e3
    if res.status != 200:
        raise RuntimeError(f"suggest answered {res.status}: {data[:200]!r}")
    return dt, json.loads(data)


def stats(ms: list[float]) -> dict:
    a = np.asarray(ms)
    return {"n": int(a.size), "p50_ms": float(np.percentile(a, 50)), "p95_ms": float(np.percentile(a, 95)),
            "p99_ms": float(np.percentile(a, 99)), "mean_ms": float(a.mean()), "max_ms": float(a.max())}


def run(ruleset: str, n_requests: int, n_clients: int, seed: int = 0) -> dict:
    sug, kind = suggester_for(ruleset)
    rng = np.random.default_rng(seed)
    app = create_app({ruleset: sug}, rulesets=[ruleset])
    out: dict = {"ruleset": ruleset, "model": kind}
    with BackgroundServer(app) as srv:
        conn = http.client.HTTPConnection(srv.host, srv.port, timeout=60)
        for _ in range(10):  # warm-up: thread pool, torch kernels
            post(conn, body(ruleset, rng))

        seq, server = [], []
        for _ in range(n_requests):
            dt, res = post(conn, body(ruleset, rng))
            seq.append(dt)
            server.append(res["elapsed_ms"])
        out["sequential"] = stats(seq)
        out["sequential_server_side"] = stats(server)

        per_client = max(1, n_requests // n_clients)
        payloads = [[body(ruleset, rng) for _ in range(per_client)] for _ in range(n_clients)]
        times: list[list[float]] = [[] for _ in range(n_clients)]
        errors: list[BaseException] = []
        barrier = threading.Barrier(n_clients)

        def client(i):
            try:
                c = http.client.HTTPConnection(srv.host, srv.port, timeout=60)
                barrier.wait()
                for p in payloads[i]:
                    times[i].append(post(c, p)[0])
                c.close()
            except BaseException as exc:  # noqa: BLE001 - reported after the join
                errors.append(exc)

        threads = [threading.Thread(target=client, args=(i,)) for i in range(n_clients)]
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        wall = time.perf_counter() - t0
        if errors:
            raise errors[0]
        out["concurrent"] = {**stats([t for ts in times for t in ts]), "clients": n_clients,
                             "requests_per_s": sum(map(len, times)) / wall}

        # reference rows: the library call alone, and a suggestion's GLB
        direct = []
        for _ in range(50):
            strokes = [np.asarray(s) for s in vase_strokes(rng)]
            t0 = time.perf_counter()
            sug.suggest_strokes(strokes, CANVAS, stroke_width=4.0, k=3)
            direct.append((time.perf_counter() - t0) * 1e3)
        out["library_call"] = stats(direct)
        conn.close()  # idle past uvicorn's keep-alive during the library rows
        conn = http.client.HTTPConnection(srv.host, srv.port, timeout=60)
        cold, warm = [], []
        space = sug.ruleset.space
        for i in range(10):
            payload = json.dumps({"ruleset": ruleset, "params": space.sample(1000 + i), "format": "glb"}).encode()
            for bucket in (cold, warm):
                t0 = time.perf_counter()
                conn.request("POST", "/api/build", body=payload, headers={"Content-Type": "application/json"})
                r = conn.getresponse()
                r.read()
                bucket.append((time.perf_counter() - t0) * 1e3)
                if r.status != 200:
                    raise RuntimeError(f"build answered {r.status}")
        out["mesh_first_fetch"] = stats(cold)
        out["mesh_cached_fetch"] = stats(warm)
        conn.close()
    return out


def markdown(r: dict, meta: dict) -> str:
    def row(name, s, extra=""):
        return (f"| {name} | {s['n']} | {s['p50_ms']:.1f} | {s['p95_ms']:.1f} | {s['p99_ms']:.1f} | "
                f"{s['mean_ms']:.1f} |{extra}")

    verdict = "meets" if r["sequential"]["p95_ms"] <= TARGET_P95_MS and r["concurrent"]["p95_ms"] <= TARGET_P95_MS \
        else "misses"
    lines = [
        "# Web app benchmark",
        "",
        f"POST /api/suggest with stroke JSON (4 strokes, ~100 points, k=3) on loopback, rule set "
        f"**{r['ruleset']}**, {r['model']} model. {meta['cpus']} CPUs, {meta['when']}; 1-minute load "
        f"average {meta['load_before']:.1f} before, {meta['load_after']:.1f} after"
        + (" (above the CPU count: other jobs shared the machine)"
           if max(meta['load_before'], meta['load_after']) > meta['cpus'] else "")
        + f". Target p95 <= {TARGET_P95_MS:.0f} ms: this run "
        f"**{verdict}** it.",
        "",
        "| row | requests | p50 ms | p95 ms | p99 ms | mean ms |",
        "|---|---|---|---|---|---|",
        row("sequential, 1 client (round trip)", r["sequential"]),
        row("sequential, server-side time", r["sequential_server_side"]),
        row(f"{r['concurrent']['clients']} concurrent clients (round trip)", r["concurrent"]),
        row("library call alone (Suggester.suggest_strokes)", r["library_call"]),
        row("POST /api/build GLB, new parameters (build + export)", r["mesh_first_fetch"]),
        row("POST /api/build GLB, same parameters again (cached)", r["mesh_cached_fetch"]),
        "",
        f"Concurrent throughput: {r['concurrent']['requests_per_s']:.1f} requests/s.",
        "",
        "Rerun: `.venv/bin/python benchmarks/web.py`",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ruleset", default="containers")
    ap.add_argument("--requests", type=int, default=200)
    ap.add_argument("--clients", type=int, default=4)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    load_before = os.getloadavg()[0]
    result = run(args.ruleset, args.requests, args.clients)
    meta = {"cpus": os.cpu_count(), "python": platform.python_version(),
            "when": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "load_before": load_before, "load_after": os.getloadavg()[0], "target_p95_ms": TARGET_P95_MS}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "web.json").write_text(json.dumps({"meta": meta, **result}, indent=1))
    md = markdown(result, meta)
    (args.out / "web.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
