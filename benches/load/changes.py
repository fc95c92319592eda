#!/usr/bin/env python3
"""A change's cost through HTTP, on two servers side by side (a 3-bounce and a direct-only bake).

    python3 benches/load/changes.py BOUNCED_URL DIRECT_URL [--rounds 15]

What a client of the change protocol (docs/protocol.md) pays per change, as the issue on live
cost with bounces measured it. For each change (the issue's four: two spots switched, a small
sculpture and the sunlit plinth hidden; and a wide lamp switched) and its undo, on each server
in turn: one PATCH (its round trip on a kept-alive connection, and the server's own
`recomposite_ms`), then one `GET /api/bundle?since=V` (its round trip and bytes), interleaved
round by round so a change in the machine's load hits both servers alike. Prints the medians
and the bounced/direct ratios. Standard library only.
"""

import argparse
import http.client
import json
import statistics
import sys
import time
import urllib.parse

CHANGES = [
    ("spot_display", "lights", "on"),
    ("spot_sculpture", "lights", "on"),
    ("sculpture_1", "objects", "visible"),
    ("plinth_sun", "objects", "visible"),
    # A wide light: a point lamp without a range, 612 of the 1024 tiles.
    ("lamp_row", "lights", "on"),
]


class Server:
    """One kept-alive connection to a relight server."""

    def __init__(self, url):
        parts = urllib.parse.urlsplit(url)
        self.name = url
        self.connection = http.client.HTTPConnection(parts.hostname, parts.port, timeout=60)

    def request(self, method, path, body=None):
        headers = {"Content-Type": "application/json"} if body is not None else {}
        started = time.perf_counter()
        self.connection.request(method, path, body=body, headers=headers)
        response = self.connection.getresponse()
        data = response.read()
        elapsed = (time.perf_counter() - started) * 1e3
        if response.status not in (200, 304):
            sys.exit(f"{self.name}{path}: {response.status} {data[:200]!r}")
        return response.status, data, elapsed

    def version(self):
        return json.loads(self.request("GET", "/api/health")[1])["version"]


def one_change(server, name, kind, field, value):
    """(PATCH ms, server recomposite ms, bundle ms, bundle bytes, png tiles)."""
    since = server.version()
    body = json.dumps({field: value})
    _, answer, patch_ms = server.request("PATCH", f"/api/{kind}/{name}", body)
    applied = json.loads(answer)
    status, bundle, bundle_ms = server.request("GET", f"/api/bundle?since={since}")
    return (
        patch_ms,
        applied["recomposite_ms"],
        bundle_ms,
        len(bundle) if status == 200 else 0,
        len(applied.get("png_tiles", [])),
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bounced")
    parser.add_argument("direct")
    parser.add_argument("--rounds", type=int, default=15)
    args = parser.parse_args()
    servers = {"3 bounces": Server(args.bounced), "direct": Server(args.direct)}
    samples = {(c[0], s): [] for c in CHANGES for s in servers}
    for _ in range(args.rounds):
        for name, kind, field in CHANGES:
            for value in (False, True):
                for label, server in servers.items():
                    samples[(name, label)].append(one_change(server, name, kind, field, value))
    with open("/proc/loadavg") as f:
        load = " ".join(f.read().split()[:3])
    print(f"medians of {2 * args.rounds} changes each (off and on), load average {load}")
    header = ("change", "bake", "PATCH ms", "server ms", "bundle ms", "bundle B", "PNG tiles")
    print("| " + " | ".join(header) + " |")
    print("|" + " --- |" * len(header))
    for name, _, _ in CHANGES:
        medians = {}
        for label in servers:
            columns = list(zip(*samples[(name, label)]))
            medians[label] = [statistics.median(c) for c in columns]
            patch, server_ms, bundle_ms, size, tiles = medians[label]
            print(f"| `{name}` | {label} | {patch:.2f} | {server_ms:.2f} | {bundle_ms:.2f} | "
                  f"{size:.0f} | {tiles:.0f} |")
        b, d = medians["3 bounces"], medians["direct"]
        ratio = lambda k: b[k] / d[k] if d[k] > 0 else float("inf")
        print(f"| | ratio | {ratio(0):.2f}× | {ratio(1):.2f}× | {ratio(2):.2f}× | "
              f"{ratio(3):.2f}× | |")


if __name__ == "__main__":
    main()
