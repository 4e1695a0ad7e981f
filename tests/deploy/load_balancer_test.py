#!/usr/bin/env python3
"""The deployment of deploy/compose without Docker, all on loopback: two real hivt-server
replicas behind a real nginx (Debian's) with deploy/compose's gRPC proxy settings, scraped by a
real Prometheus. Checks that load through nginx reaches both replicas, that Prometheus scrapes
both and can answer every query of the Grafana dashboard, that killing a replica under load
costs the client only UNAVAILABLE answers for a short window after which the survivor takes
all calls, and that the survivor drains cleanly on SIGTERM."""

import argparse
import ctypes
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.parse
import urllib.request

# Client errors a replica's death may cause: calls it had accepted and did not answer.
RETRIABLE_CODES = {"UNAVAILABLE"}
# From the kill to the last failed call. In-flight calls fail at once (the kernel resets the
# dead process's connections); the bound leaves room for a loaded 2-core ASan machine.
FAILOVER_WINDOW_S = 5.0
CALLERS = 4
# Generous: an ASan build on a busy machine starts slowly; every wait polls and ends early.
START_TIMEOUT_S = 90.0
SCRAPE_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 30.0


class Failure(Exception):
    pass


class Stopped(Exception):
    pass


def on_signal(signum, _frame):
    raise Stopped(f"signal {signum}")


def die_with_parent():
    # The children go if this script is killed (a ctest timeout sends SIGKILL).
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def free_port():
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def http_get(url, timeout=5.0):
    with urllib.request.urlopen(url, timeout=timeout) as answer:
        return answer.read().decode()


def expect_drained(name, process, log):
    """Waits for `process`, just sent SIGTERM, to drain and exit 0."""
    try:
        code = process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise Failure(f"{name} did not stop within {STOP_TIMEOUT_S:.0f} s of SIGTERM")
    process.expected_exit = True
    if code != 0:
        raise Failure(f"{name} exited {code} after SIGTERM:\n{tail(log)}")


def tail(path, lines=25):
    try:
        with open(path, errors="replace") as f:
            return "".join(f.readlines()[-lines:])
    except OSError as error:
        return f"({error})\n"


class Deployment:
    """Owns every process the test starts and their logs under one temporary directory."""

    def __init__(self, args, work):
        self.args = args
        self.work = work
        self.processes = []  # (name, Popen, log path)
        self.other_logs = []  # written by the processes themselves
        self.env = dict(os.environ)
        # As scripts/test.sh: libtorch and gRPC keep allocations until exit; leaks are not ours.
        self.env["ASAN_OPTIONS"] = "detect_leaks=0:" + self.env.get("ASAN_OPTIONS", "")

    def start(self, name, argv):
        log = os.path.join(self.work, f"{name}.log")
        with open(log, "wb") as out:
            process = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT, env=self.env,
                                       cwd=self.work, preexec_fn=die_with_parent)
        self.processes.append((name, process, log))
        return process, log

    def check_alive(self):
        for name, process, log in self.processes:
            if getattr(process, "expected_exit", False):
                continue
            if process.poll() is not None:
                raise Failure(f"{name} exited with {process.returncode}:\n{tail(log)}")

    def wait_for(self, what, probe, timeout):
        deadline = time.monotonic() + timeout
        while True:
            self.check_alive()
            result = probe()
            if result:
                return result
            if time.monotonic() > deadline:
                raise Failure(f"timed out after {timeout:.0f} s waiting for {what}")
            time.sleep(0.1)

    def stop_all(self):
        for _, process, _ in self.processes:
            if process.poll() is None:
                process.terminate()
        deadline = time.monotonic() + 10
        for _, process, _ in self.processes:
            try:
                process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()

    def dump_logs(self):
        for log in [log for _, _, log in self.processes] + self.other_logs:
            sys.stderr.write(f"--- {log}, last lines:\n{tail(log)}")

    def client(self, *argv, timeout=60.0):
        return subprocess.run([self.args.client, *argv], capture_output=True, text=True,
                              env=self.env, timeout=timeout, cwd=self.work)


class Replica:
    def __init__(self, deployment, name):
        self.name = name
        # Constant velocity: what is checked is the balancing, scraping and failover, which
        # need many calls within seconds, more than the bundled HiVT answers on the ASan build.
        self.process, self.log = deployment.start(
            name, [deployment.args.server, "--config", deployment.args.config, "--listen",
                   "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0",
                   "--predictor", "constant_velocity"])
        self.listen = self.metrics = None

    def read_ports(self):
        with open(self.log, errors="replace") as f:
            found = re.search(r"server_started listen=(\S+) metrics=(\S+)", f.read())
        if found:
            self.listen, self.metrics = found.group(1), found.group(2)
        return found is not None

    def predict_calls(self):
        """Predict calls this replica answered, all codes, from its /metrics."""
        total = 0.0
        for line in http_get(f"http://{self.metrics}/metrics").splitlines():
            found = re.match(r"hivt_requests_total\{([^}]*)\} (\S+)$", line)
            if found and 'method="Predict"' in found.group(1):
                total += float(found.group(2))
        return int(total)


def write_nginx_config(args, work, port, replicas):
    """deploy/compose's nginx setup for loopback replicas: its upstream parameters, and its
    proxy settings included as they are; pid, logs and temp files in the test's directory."""
    compose_dir = os.path.join(args.source_dir, "deploy", "compose", "nginx")
    with open(os.path.join(compose_dir, "nginx.conf")) as f:
        compose = f.read()
    server_params = re.search(r"^\s*server\s+hivt:50051\s+([^;]*);", compose, re.M)
    keepalive = re.search(r"^\s*keepalive\s+(\d+);", compose, re.M)
    if not server_params or not keepalive:
        raise Failure("deploy/compose/nginx/nginx.conf: no `server hivt:50051 ...;` or keepalive")
    prefix = os.path.join(work, "nginx")
    os.makedirs(prefix, exist_ok=True)
    servers = "".join(f"        server {r.listen} {server_params.group(1)};\n" for r in replicas)
    temp_paths = "".join(f"    {kind}_temp_path {prefix}/{kind}_temp;\n"
                         for kind in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    # One process, which PR_SET_PDEATHSIG takes down with the script; a master would leave its
    # workers (and the port) behind.
    config = f"""daemon off;
master_process off;
pid {prefix}/nginx.pid;
error_log {prefix}/error.log info;
events {{
    worker_connections 512;
}}
http {{
    access_log {prefix}/access.log;
{temp_paths}    upstream hivt {{
{servers}        keepalive {keepalive.group(1)};
    }}
    server {{
        listen 127.0.0.1:{port} http2;
        include {compose_dir}/grpc_proxy.conf;
    }}
}}
"""
    path = os.path.join(prefix, "nginx.conf")
    with open(path, "w") as f:
        f.write(config)
    return prefix, path


def write_prometheus_config(work, replicas):
    path = os.path.join(work, "prometheus.yml")
    targets = ", ".join(f'"{r.metrics}"' for r in replicas)
    with open(path, "w") as f:
        f.write(f"""global:
  scrape_interval: 1s
  scrape_timeout: 1s
scrape_configs:
  - job_name: hivt
    static_configs:
      - targets: [{targets}]
""")
    return path


def prometheus_query(address, query):
    url = f"http://{address}/api/v1/query?" + urllib.parse.urlencode({"query": query})
    try:
        answer = json.loads(http_get(url))
    except (OSError, ValueError) as error:
        raise Failure(f"Prometheus query {query!r}: {error}")
    if answer.get("status") != "success":
        raise Failure(f"Prometheus query {query!r}: {answer}")
    return answer["data"]["result"]


def run_bench(deployment, target, duration_s, background=False):
    argv = [deployment.args.client, "bench", "--target", target, "--scenes",
            os.path.join(deployment.args.source_dir, "data", "scenes"), "--predict", "focal",
            "--mode", "closed", "--concurrency", str(CALLERS), "--duration", str(duration_s),
            "--warmup", "0", "--timeout", "20", "--json", "--no-progress"]
    if background:
        out = open(os.path.join(deployment.work, "bench-failover.json"), "w")
        process = subprocess.Popen(argv, stdout=out, stderr=subprocess.PIPE, text=True,
                                   env=deployment.env, cwd=deployment.work,
                                   preexec_fn=die_with_parent)
        out.close()
        return process
    result = subprocess.run(argv, capture_output=True, text=True, env=deployment.env,
                            cwd=deployment.work, timeout=duration_s + 60)
    return parse_bench(result.returncode, result.stdout, result.stderr)


def parse_bench(returncode, stdout, stderr):
    try:
        report = json.loads(stdout)
    except ValueError:
        raise Failure(f"hivt-client bench exited {returncode} without a report:\n{stderr}")
    report["exit_code"] = returncode
    return report


def find_binary(name, flag_value):
    path = flag_value or shutil.which(name) or shutil.which(name, path="/usr/sbin:/usr/bin")
    if not path or not os.access(path, os.X_OK):
        raise Failure(f"{name} not found: install the Debian package {name} "
                      "(scripts/install-deps.sh installs it from scripts/debian-packages.txt)")
    return path


def start_nginx(deployment, nginx, replicas):
    for _ in range(3):
        port = free_port()
        prefix, config = write_nginx_config(deployment.args, deployment.work, port, replicas)
        checked = subprocess.run([nginx, "-t", "-p", prefix, "-c", config, "-e",
                                  f"{prefix}/error.log"], capture_output=True, text=True)
        if checked.returncode != 0:
            raise Failure(f"nginx -t rejects the config:\n{checked.stderr}")
        process, log = deployment.start(
            "nginx", [nginx, "-p", prefix, "-c", config, "-e", f"{prefix}/error.log"])
        deployment.other_logs.append(f"{prefix}/error.log")
        target = f"127.0.0.1:{port}"
        deadline = time.monotonic() + START_TIMEOUT_S
        while process.poll() is None and time.monotonic() < deadline:
            if deployment.client("health", "--target", target, "--timeout", "5").returncode == 0:
                return target
            time.sleep(0.1)
        if process.poll() is None:
            raise Failure(f"no SERVING through nginx on {target}:\n"
                          f"{tail(f'{prefix}/error.log')}")
        # Lost the port to someone else between probing and binding: try another.
        process.expected_exit = True
    raise Failure(f"nginx did not start:\n{tail(log)}\n{tail(f'{prefix}/error.log')}")


def start_prometheus(deployment, prometheus, replicas):
    config = write_prometheus_config(deployment.work, replicas)
    for _ in range(3):
        address = f"127.0.0.1:{free_port()}"
        process, log = deployment.start(
            "prometheus", [prometheus, f"--config.file={config}",
                           f"--storage.tsdb.path={deployment.work}/prometheus-data",
                           f"--web.listen-address={address}"])

        def ready():
            if process.poll() is not None:
                return True
            try:
                http_get(f"http://{address}/-/ready", timeout=2)
                return True
            except OSError:
                return False

        deadline = time.monotonic() + START_TIMEOUT_S
        while not ready() and time.monotonic() < deadline:
            time.sleep(0.1)
        if process.poll() is None:
            if not ready():
                raise Failure(f"Prometheus not ready on {address}:\n{tail(log)}")
            return address
        process.expected_exit = True
    raise Failure(f"Prometheus did not start:\n{tail(log)}")


def check_balanced(report, replicas, before, phase):
    if report["exit_code"] != 0 or set(report["by_code"]) != {"OK"}:
        raise Failure(f"{phase}: expected only OK answers, got {report['by_code']}")
    served = [r.predict_calls() - b for r, b in zip(replicas, before)]
    calls = report["requests"]
    print(f"{phase}: {calls} calls through nginx, "
          + ", ".join(f"{r.name} {n}" for r, n in zip(replicas, served)))
    if sum(served) != calls:
        raise Failure(f"{phase}: the replicas answered {served}, the client sent {calls}")
    for replica, n in zip(replicas, served):
        if n < calls / (4 * len(replicas)):
            raise Failure(f"{phase}: {replica.name} answered {n} of {calls} calls; nginx should "
                          "spread calls over every replica")


def check_scraped(deployment, prometheus, replicas):
    want = {r.metrics: r.predict_calls() for r in replicas}

    def scraped():
        up = {s["metric"]["instance"]: s["value"][1]
              for s in prometheus_query(prometheus, 'up{job="hivt"}')}
        calls = {s["metric"]["instance"]: int(float(s["value"][1])) for s in prometheus_query(
            prometheus, 'sum by (instance) (hivt_requests_total{method="Predict"})')}
        return all(up.get(i) == "1" and calls.get(i) == n for i, n in want.items())

    deployment.wait_for(f"Prometheus to scrape both replicas ({want})", scraped,
                        SCRAPE_TIMEOUT_S)
    print(f"Prometheus: both targets up, Predict counts as on the replicas {want}")


def check_dashboard(deployment, prometheus):
    """Every query of the Grafana dashboard parses and finds series: the metric names exist."""
    path = os.path.join(deployment.args.source_dir, "deploy", "compose", "grafana",
                        "dashboards", "hivt.json")
    with open(path) as f:
        dashboard = json.load(f)
    queries = [t["expr"] for p in dashboard["panels"] for t in p.get("targets", [])]
    if not queries:
        raise Failure(f"{path}: no queries")
    empty = list(queries)

    def answered():
        # A rate needs two scrapes in its window: poll until there are.
        empty[:] = [q for q in empty
                    if not prometheus_query(prometheus, q.replace("$__rate_interval", "30s"))]
        return not empty

    try:
        deployment.wait_for("series for every dashboard query", answered, SCRAPE_TIMEOUT_S)
    except Failure as error:
        raise Failure(f"{error}; {path}: queries without series: {empty}")
    print(f"Grafana dashboard: all {len(queries)} queries answered with series")


def check_failover(deployment, target, victim, survivor):
    victim_before, survivor_before = victim.predict_calls(), survivor.predict_calls()
    bench = run_bench(deployment, target, 10, background=True)
    def both_serving():
        if bench.poll() is not None:
            raise Failure(f"hivt-client bench exited {bench.returncode} before the kill:\n"
                          f"{bench.stderr.read()}")
        return (victim.predict_calls() >= victim_before + 10
                and survivor.predict_calls() >= survivor_before + 10)

    # Kill only once calls reach both replicas in this run.
    deployment.wait_for("calls to reach both replicas before the kill", both_serving,
                        START_TIMEOUT_S)
    survivor_at_kill = survivor.predict_calls()
    killed_at = time.time()
    victim.process.kill()
    victim.process.wait()
    victim.process.expected_exit = True
    try:
        _, stderr = bench.communicate(timeout=90)
    except subprocess.TimeoutExpired:
        bench.kill()
        raise Failure("hivt-client bench did not finish after the kill")
    with open(os.path.join(deployment.work, "bench-failover.json")) as f:
        report = parse_bench(bench.returncode, f.read(), stderr)

    errors = {c: n for c, n in report["by_code"].items() if c != "OK"}
    if set(errors) - RETRIABLE_CODES:
        raise Failure(f"failover: non-retriable errors {errors} (all answers {report['by_code']})")
    window = 0.0
    if errors:
        spans = report["errors"]
        first = min(report["start_unix_s"] + s["first_s"] for s in spans.values())
        last = max(report["start_unix_s"] + s["last_s"] for s in spans.values())
        # Clock resolution only: no call can fail before the kill.
        if first < killed_at - 0.05:
            raise Failure(f"failover: errors {first - killed_at:.3f} s before the kill")
        window = last - killed_at
        if window > FAILOVER_WINDOW_S:
            raise Failure(f"failover: errors until {window:.2f} s after the kill "
                          f"(bound {FAILOVER_WINDOW_S} s): {spans}")
    taken_over = survivor.predict_calls() - survivor_at_kill
    print(f"failover: {report['requests']} calls, {report['by_code'].get('OK', 0)} OK, "
          f"errors {errors or 'none'}, last error {window:.3f} s after the kill; "
          f"{survivor.name} answered {taken_over} calls after it")
    if taken_over < 10:
        raise Failure(f"failover: {survivor.name} answered only {taken_over} calls after the kill")


def check_prometheus_sees_death(deployment, prometheus, victim, survivor):
    def noticed():
        up = {s["metric"]["instance"]: s["value"][1]
              for s in prometheus_query(prometheus, 'up{job="hivt"}')}
        return up.get(victim.metrics) == "0" and up.get(survivor.metrics) == "1"

    deployment.wait_for("Prometheus to report the killed replica down", noticed,
                        SCRAPE_TIMEOUT_S)
    print(f"Prometheus: {victim.name} up=0, {survivor.name} up=1")


def run(args, work):
    deployment = Deployment(args, work)
    try:
        replicas = [Replica(deployment, "replica-a"), Replica(deployment, "replica-b")]
        for replica in replicas:
            deployment.wait_for(f"{replica.name} to log server_started", replica.read_ports,
                                START_TIMEOUT_S)
            deployment.wait_for(
                f"{replica.name} health SERVING",
                lambda r=replica: deployment.client("health", "--target", r.listen, "--timeout",
                                                    "5").returncode == 0, START_TIMEOUT_S)
        target = start_nginx(deployment, args.nginx, replicas)
        prometheus = start_prometheus(deployment, args.prometheus, replicas)
        print(f"replicas {[(r.listen, r.metrics) for r in replicas]}, nginx {target}, "
              f"Prometheus {prometheus}")

        before = [r.predict_calls() for r in replicas]
        check_balanced(run_bench(deployment, target, 3), replicas, before, "balance")
        check_scraped(deployment, prometheus, replicas)
        check_dashboard(deployment, prometheus)

        victim, survivor = replicas
        check_failover(deployment, target, victim, survivor)
        before = [survivor.predict_calls()]
        check_balanced(run_bench(deployment, target, 2), [survivor], before, "after failover")
        check_prometheus_sees_death(deployment, prometheus, victim, survivor)

        survivor.process.send_signal(signal.SIGTERM)
        expect_drained(survivor.name, survivor.process, survivor.log)
        print(f"{survivor.name} drained and exited 0 on SIGTERM")
    except (Failure, Stopped, subprocess.TimeoutExpired, OSError):
        deployment.dump_logs()
        raise
    finally:
        deployment.stop_all()


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--server", required=True, help="hivt-server binary")
    parser.add_argument("--client", required=True, help="hivt-client binary")
    parser.add_argument("--source-dir", required=True, help="the repository root")
    parser.add_argument("--config", help="server config (default: deploy/server.yaml)")
    parser.add_argument("--nginx", help="nginx binary (default: from PATH or /usr/sbin)")
    parser.add_argument("--prometheus", help="prometheus binary (default: from PATH)")
    args = parser.parse_args()
    args.config = args.config or os.path.join(args.source_dir, "deploy", "server.yaml")
    # The children run in the test's directory.
    for name in ("server", "client", "source_dir", "config"):
        setattr(args, name, os.path.abspath(getattr(args, name)))
    try:
        args.nginx = find_binary("nginx", args.nginx)
        args.prometheus = find_binary("prometheus", args.prometheus)
    except Failure as error:
        print(f"FAILED: {error}", file=sys.stderr)
        return 1
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, on_signal)
    work = tempfile.mkdtemp(prefix="hivt-deploy-")
    started = time.monotonic()
    try:
        run(args, work)
    except (Failure, Stopped, subprocess.TimeoutExpired, OSError) as error:
        print(f"FAILED: {error}\n(logs kept in {work})", file=sys.stderr)
        return 1
    shutil.rmtree(work, ignore_errors=True)
    print(f"passed in {time.monotonic() - started:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
