"""Recording overhead on the 1 kHz tick (docs/recordings.md "Cost"): against a running
vguide-server, N realtime sessions side by side for the same time, every other one recorded
(at --rate-hz), then the tick percentiles of both halves from each session's own `stats`,
and the recording's size per minute. Standard library only.

    target/release/vguide-server --bind 127.0.0.1:8099 --db /tmp/rec-bench.db &
    python3 server/benches/recording_overhead.py --server http://127.0.0.1:8099
"""

import argparse
import json
import statistics
import time
import urllib.request


def call(method, url, token=None, body=None):
    req = urllib.request.Request(url, method=method)
    if token:
        req.add_header("Authorization", f"Bearer {token}")
    data = None
    if body is not None:
        data = json.dumps(body).encode()
        req.add_header("Content-Type", "application/json")
    with urllib.request.urlopen(req, data) as r:
        text = r.read()
        return json.loads(text) if text else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--server", required=True)
    ap.add_argument("--sessions", type=int, default=8)
    ap.add_argument("--seconds", type=float, default=20)
    ap.add_argument("--rate-hz", type=float, default=100)
    a = ap.parse_args()
    api = a.server.rstrip("/") + "/api/v1"
    sessions = [call("POST", f"{api}/sessions", body={}) for _ in range(a.sessions)]
    # Interleaved, so both halves spread alike over the real-time workers.
    recorded, plain = sessions[0::2], sessions[1::2]
    recs = [
        call("POST", f"{api}/sessions/{s['id']}/recordings", s["operator_token"],
             {"rate_hz": a.rate_hz})
        for s in recorded
    ]
    time.sleep(a.seconds)
    stats = {s["id"]: call("GET", f"{api}/sessions/{s['id']}")["stats"] for s in sessions}
    done = [
        call("POST", f"{api}/sessions/{s['id']}/recordings/stop", s["operator_token"], {})
        for s in recorded
    ]
    for s in sessions:
        call("DELETE", f"{api}/sessions/{s['id']}", s["operator_token"])
    for r in done:
        call("DELETE", f"{api}/recordings/{r['id']}")

    def summary(group):
        st = [stats[s["id"]] for s in group]
        return {
            "tick_p50_us": statistics.median(x["tick_us"]["p50"] for x in st),
            "tick_p99_us": statistics.median(x["tick_us"]["p99"] for x in st),
            "missed_pct": 100 * sum(x["missed_deadlines"] for x in st) / sum(x["ticks"] for x in st),
        }

    mb_per_min = statistics.median(r["size_bytes"] / r["duration_s"] * 60 / 1e6 for r in done)
    print(json.dumps({
        "sessions": a.sessions, "seconds": a.seconds, "rate_hz": a.rate_hz,
        "recorded": summary(recorded), "not_recorded": summary(plain),
        "dropped": sum(r["dropped"] for r in done), "mb_per_min": round(mb_per_min, 2),
        "messages": [r["messages"] for r in done],
    }, indent=1))


if __name__ == "__main__":
    main()
