# Measures relight serve under connection attacks (loopback only, bounded in count and time):
# thousands of idle connections, slow senders (one header byte a second), and long method
# names, with /api/health timed throughout and the server's memory read from /proc.
#
#   ulimit -n 40000; python3 benches/load/attack.py idle 15000     # idle connections
#   python3 benches/load/attack.py slow 2000 15                      # slow senders for 15 s
#   python3 benches/load/attack.py methods 1000 100000               # 100 KB method names
#   python3 benches/load/attack.py readers 600 10                    # 600 slow readers of the
#                                                                    # whole 512² EXR for 10 s
# The binary is target/release/relight (under CARGO_TARGET_DIR if set), or RELIGHT_BIN.
import os, re, select, socket, subprocess, sys, tempfile, time, random, string

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("RELIGHT_BIN", os.path.join(os.environ.get("CARGO_TARGET_DIR", os.path.join(REPO, "target")), "release", "relight"))
WORK = tempfile.mkdtemp(prefix="relight-attack-")

def threads(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("Threads:"):
            return int(line.split()[1])

def rss_kb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])

def start(extra, atlas=64, tile=16):
    p = subprocess.Popen([BIN, "serve", f"{REPO}/scenes/cornell.gltf", "--bake-dir", os.path.join(WORK, f"cornell-{atlas}.bake"),
        "--addr", "127.0.0.1:0", "--atlas-size", str(atlas), "--tile-size", str(tile), "--area-samples", "1",
        "--subsamples", "1", "--bounces", "0"] + extra,
        stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env={**os.environ, "NO_COLOR": "1", "RUST_LOG": "warn,relight=info"}, text=True)
    for line in p.stderr:
        m = re.search(r"serving on http://([\d.]+):(\d+)", line)
        if m:
            return p, (m.group(1), int(m.group(2)))
    raise SystemExit("no address")

def health(addr, timeout=10):
    t = time.monotonic()
    s = socket.create_connection(addr, timeout=timeout)
    s.sendall(f"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{addr[1]}\r\nConnection: close\r\n\r\n".encode())
    data = b""
    while True:
        try:
            chunk = s.recv(4096)
        except (ConnectionResetError, socket.timeout) as e:
            return None, str(e)
        if not chunk: break
        data += chunk
    s.close()
    status = data.split(b" ", 2)[1].decode() if data else "closed"
    return time.monotonic() - t, status

def count_open(socks):
    open_ = 0
    for s in socks:
        try:
            if s.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT): open_ += 1
        except BlockingIOError:
            open_ += 1
        except OSError:
            pass
    return open_

def health_samples(addr, n=10):
    out = []
    for _ in range(n):
        took, status = health(addr)
        out.append((round(took * 1000, 1) if took else None, status))
    return out

which = sys.argv[1]
if which == "idle":
    n = int(sys.argv[2])
    p, addr = start([])
    socks = []
    t = time.monotonic()
    for i in range(n):
        s = socket.socket(); s.setblocking(True)
        s.connect(addr)
        socks.append(s)
    print(f"opened {n} idle connections in {time.monotonic()-t:.2f} s")
    time.sleep(1)
    print("health (ms, status) x10:", health_samples(addr))
    print(f"idle sockets still open after 1 s: {count_open(socks)}; server RSS {rss_kb(p.pid)//1024} MiB")
    time.sleep(10)
    print(f"idle sockets still open after 11 s (header timeout 10 s): {count_open(socks)}")
    for s in socks: s.close()
    p.terminate(); p.wait()
elif which == "slow":
    n = int(sys.argv[2]); seconds = int(sys.argv[3])
    p, addr = start([])
    socks = []
    for i in range(n):
        s = socket.create_connection(addr); socks.append(s)
    t0 = time.monotonic(); samples = []
    alive = list(socks)
    while time.monotonic() - t0 < seconds:
        for s in list(alive):
            try: s.send(b"G" if s.fileno() >= 0 else b"")
            except OSError: alive.remove(s)
        # reconnect the dropped ones, as an attacker would
        for _ in range(n - len(alive)):
            try: alive.append(socket.create_connection(addr))
            except OSError: break
        took, status = health(addr)
        samples.append((round(took*1000, 1) if took else None, status))
        time.sleep(1)
    print(f"{n} slow sockets (1 byte/s, reconnecting when closed) for {seconds} s: health (ms, status):", samples)
    print(f"server RSS {rss_kb(p.pid)//1024} MiB")
    p.terminate(); p.wait()
elif which == "methods":
    n = int(sys.argv[2]); size = int(sys.argv[3])
    p, addr = start([])
    before = rss_kb(p.pid)
    for i in range(n):
        name = "".join(random.choice(string.ascii_uppercase) for _ in range(size))
        s = socket.create_connection(addr)
        s.sendall(f"{name} /api/health HTTP/1.1\r\nHost: 127.0.0.1:{addr[1]}\r\nConnection: close\r\n\r\n".encode())
        while s.recv(65536): pass
        s.close()
    after = rss_kb(p.pid)
    s = socket.create_connection(addr)
    s.sendall(f"GET /metrics HTTP/1.1\r\nHost: 127.0.0.1:{addr[1]}\r\nConnection: close\r\n\r\n".encode())
    data = b""
    while True:
        c = s.recv(65536)
        if not c: break
        data += c
    body = data.split(b"\r\n\r\n", 1)[1]
    other = [l for l in body.decode().splitlines() if 'method="other"' in l]
    print(f"{n} requests with {size}-byte method names: RSS {before//1024} -> {after//1024} MiB; /metrics {len(body)} bytes; {other}")
    p.terminate(); p.wait()
elif which == "readers":
    # Slow readers of the whole atlas: each asks for the EXR and reads 4 KiB a second (a small
    # receive buffer, so the server holds the rest), then all go; the server's memory is read
    # before, while they read, and 2 s and 10 s after they went.
    n = int(sys.argv[2]); seconds = int(sys.argv[3])
    p, addr = start(["--max-connections", str(n + 64)], atlas=512, tile=32)
    health(addr)
    before = rss_kb(p.pid)
    socks = []
    for i in range(n):
        s = socket.socket()
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        s.connect(addr)
        s.sendall(f"GET /api/lightmap.exr HTTP/1.1\r\nHost: 127.0.0.1:{addr[1]}\r\n\r\n".encode())
        socks.append(s)
    got = [0] * n
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        for i, s in enumerate(socks):
            try:
                got[i] += len(s.recv(4096, socket.MSG_DONTWAIT))
            except (BlockingIOError, OSError):
                pass
        time.sleep(1)
    during = rss_kb(p.pid)
    during_threads = threads(p.pid)
    for s in socks: s.close()
    time.sleep(2)
    after2 = rss_kb(p.pid)
    time.sleep(8)
    after10 = rss_kb(p.pid)
    took, status = health(addr)
    print(f"{n} slow readers of the 512² EXR for {seconds} s (read {sum(got)//1024} KiB in all): "
          f"RSS {before//1024} MiB before, {during//1024} while reading, {after2//1024} 2 s after, "
          f"{after10//1024} 10 s after; {during_threads} threads while reading; health {status}")
    p.terminate(); p.wait()
