"""deploy/compose without Docker, all on loopback, as the tests of tests/deploy run it: real
hivt-server replicas on free ports behind a real nginx (Debian's) that runs a
deploy/compose/nginx config with only its addresses and paths rewritten. Owns every process it
starts, kills them with the script, and keeps their logs under the test's directory."""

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
import urllib.request

# Generous: an ASan build on a busy machine starts slowly; every wait polls and ends early.
START_TIMEOUT_S = 90.0
STOP_TIMEOUT_S = 30.0
# The port the compose nginx configs listen on and proxy to.
GRPC_PORT = 50051

class Failure(Exception):
    pass


class Stopped(Exception):
    pass


# What a test fails with: run_test prints it and exits 1. Anything else is a bug in the test.
TEST_ERRORS = (Failure, Stopped, subprocess.TimeoutExpired, OSError)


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


def tail(path, lines=25):
    try:
        with open(path, errors="replace") as f:
            return "".join(f.readlines()[-lines:])
    except OSError as error:
        return f"({error})\n"


def expect_drained(name, process, log):
    """Waits for `process`, just sent SIGTERM, to drain and exit 0."""
    try:
        code = process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise Failure(f"{name} did not stop within {STOP_TIMEOUT_S:.0f} s of SIGTERM")
    process.expected_exit = True
    if code != 0:
        raise Failure(f"{name} exited {code} after SIGTERM:\n{tail(log)}")


def kill(process):
    """SIGKILL, as a crash or an OOM kill ends a replica; returns once it is gone."""
    process.kill()
    process.wait()
    process.expected_exit = True


def find_binary(name, flag_value):
    path = flag_value or shutil.which(name) or shutil.which(name, path="/usr/sbin:/usr/bin")
    if not path or not os.access(path, os.X_OK):
        raise Failure(f"{name} not found: install the Debian package {name} "
                      "(scripts/install-deps.sh installs it from scripts/debian-packages.txt)")
    return path


class Deployment:
    """Owns every process the test starts and their logs under one temporary directory. As a
    context manager it prints the logs when the body fails and stops every process after it."""

    def __init__(self, args, work):
        self.args = args
        self.work = work
        self.processes = []  # (name, Popen, log path)
        self.other_logs = []  # written by the processes themselves
        self.env = dict(os.environ)
        # As scripts/test.sh: libtorch and gRPC keep allocations until exit; leaks are not ours.
        self.env["ASAN_OPTIONS"] = "detect_leaks=0:" + self.env.get("ASAN_OPTIONS", "")

    def __enter__(self):
        return self

    def __exit__(self, error_type, _error, _traceback):
        try:
            if error_type is not None:
                self.dump_logs()
        finally:
            self.stop_all()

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


def metric_samples(text, name):
    """(labels, value) of every sample of the metric `name` in a Prometheus text page."""
    samples = []
    for line in text.splitlines():
        found = re.match(re.escape(name) + r"(?:\{([^}]*)\})? (\S+)$", line)
        if found:
            labels = dict(re.findall(r'(\w+)="([^"]*)"', found.group(1) or ""))
            samples.append((labels, float(found.group(2))))
    return samples


class Replica:
    """One hivt-server on free loopback ports, with `flags` after the config's."""

    def __init__(self, deployment, name, flags=()):
        self.name = name
        self.process, self.log = deployment.start(
            name, [deployment.args.server, "--config", deployment.args.config, "--listen",
                   "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0", *flags])
        self.listen = self.metrics = None

    def read_ports(self):
        with open(self.log, errors="replace") as f:
            found = re.search(r"server_started listen=(\S+) metrics=(\S+)", f.read())
        if found:
            self.listen, self.metrics = found.group(1), found.group(2)
        return found is not None

    def metric(self, name, match=lambda labels: True):
        """The sum of this replica's samples of `name` whose labels `match`, from its /metrics."""
        text = http_get(f"http://{self.metrics}/metrics")
        return sum(value for labels, value in metric_samples(text, name) if match(labels))

    def predict_calls(self):
        """Predict calls this replica answered, all codes."""
        return int(self.metric("hivt_requests_total",
                               lambda labels: labels.get("method") == "Predict"))


def start_replicas(deployment, names, flags=()):
    """Replicas named `names`, started together; returns once each answers health SERVING."""
    replicas = [Replica(deployment, name, flags) for name in names]
    for replica in replicas:
        deployment.wait_for(f"{replica.name} to log server_started", replica.read_ports,
                            START_TIMEOUT_S)
        deployment.wait_for(
            f"{replica.name} health SERVING",
            lambda r=replica: deployment.client("health", "--target", r.listen, "--timeout",
                                                "5").returncode == 0, START_TIMEOUT_S)
    return replicas


def compose_nginx_path(source_dir, config_name):
    return os.path.join(source_dir, "deploy", "compose", "nginx", config_name)


def upstream_server_names(config):
    """The replica addresses (HOST:PORT) an nginx config's upstream lists, in order."""
    return re.findall(r"^[ \t]*server[ \t]+([^\s;{]+:\d+)\b[^;{]*;", strip_comments(config),
                      re.M)


def strip_comments(config):
    return re.sub(r"#[^\n]*", "", config)


def loopback_nginx_config(source_dir, config_name, prefix, listen, upstreams):
    """The compose nginx config `config_name` of the tree `source_dir` rewritten to run here: on
    `listen` in front of the replica addresses `upstreams`, including grpc_proxy.conf from the
    source tree, with pid, logs and temp files under `prefix`, in one process (which
    PR_SET_PDEATHSIG takes down with the script; a master would leave its workers and the port
    behind). The rest stays as written, so that tests run the deployed upstream and proxy
    settings. An upstream that names one server (one DNS name for every replica, as compose's
    `hivt`) gets a server line per address with its parameters; one that lists the replicas
    one by one must list as many as there are addresses, the i-th standing for the i-th."""
    with open(compose_nginx_path(source_dir, config_name)) as f:
        config = "".join(f"{line}\n" for line in strip_comments(f.read()).splitlines()
                         if line.strip())

    def replace_once(pattern, replacement, what):
        nonlocal config
        config, count = re.subn(pattern, replacement, config, flags=re.M)
        if count != 1:
            raise Failure(f"{config_name}: expected one {what}, found {count}")

    servers = list(re.finditer(r"^[ \t]*server[ \t]+[^\s;{]+:\d+\b([^;{]*);[ \t]*\n", config,
                               re.M))
    if len(servers) == 1:
        parameters = [servers[0].group(1)] * len(upstreams)
    elif len(servers) == len(upstreams):
        parameters = [server.group(1) for server in servers]
    else:
        raise Failure(f"{config_name}: its upstream lists {len(servers)} servers, the test runs "
                      f"{len(upstreams)} replicas")
    lines = "".join(f"        server {address}{params};\n"
                    for address, params in zip(upstreams, parameters))
    config = (config[:servers[0].start()] + lines
              + "".join(config[a.end():b.start()] for a, b in zip(servers, servers[1:]))
              + config[servers[-1].end():])

    config = re.sub(r"^[ \t]*(worker_processes|daemon|master_process|pid|error_log|access_log)"
                    r"\s[^;]*;[ \t]*\n", "", config, flags=re.M)
    temp_paths = "".join(f"    {kind}_temp_path {prefix}/{kind}_temp;\n"
                         for kind in ("client_body", "proxy", "fastcgi", "uwsgi", "scgi"))
    replace_once(r"^http\s*\{[ \t]*\n",
                 f"http {{\n    access_log {prefix}/access.log;\n{temp_paths}", "http block")
    replace_once(rf"\blisten\s+{GRPC_PORT}\b", f"listen {listen}", f"listen {GRPC_PORT}")
    grpc_proxy = os.path.abspath(compose_nginx_path(source_dir, "grpc_proxy.conf"))
    replace_once(r"\binclude\s+grpc_proxy\.conf;", f"include {grpc_proxy};",
                 "include grpc_proxy.conf")
    return (f"daemon off;\nmaster_process off;\npid {prefix}/nginx.pid;\n"
            f"error_log {prefix}/error.log info;\n{config}")


def write_nginx_config(args, work, port, replicas, config_name):
    prefix = os.path.join(work, "nginx")
    os.makedirs(prefix, exist_ok=True)
    config = loopback_nginx_config(args.source_dir, config_name, prefix, f"127.0.0.1:{port}",
                                   [r.listen for r in replicas])
    path = os.path.join(prefix, "nginx.conf")
    with open(path, "w") as f:
        f.write(config)
    return prefix, path


def start_nginx(deployment, nginx, replicas, config_name="nginx.conf"):
    """nginx with deploy/compose/nginx/`config_name` in front of `replicas`; returns its
    HOST:PORT once a health call through it answers SERVING."""
    for _ in range(3):
        port = free_port()
        prefix, config = write_nginx_config(deployment.args, deployment.work, port, replicas,
                                            config_name)
        checked = subprocess.run([nginx, "-t", "-p", prefix, "-c", config, "-e",
                                  f"{prefix}/error.log"], capture_output=True, text=True)
        if checked.returncode != 0:
            raise Failure(f"nginx -t rejects {config_name}:\n{checked.stderr}")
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


def parse_bench(returncode, stdout, stderr):
    """The report of `hivt-client bench --json`, with its exit code."""
    try:
        report = json.loads(stdout)
    except ValueError:
        raise Failure(f"hivt-client bench exited {returncode} without a report:\n{stderr}")
    report["exit_code"] = returncode
    return report


def argument_parser(description):
    """The flags every loopback test takes; a test adds its own."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--server", required=True, help="hivt-server binary")
    parser.add_argument("--client", required=True, help="hivt-client binary (health probes)")
    parser.add_argument("--source-dir", required=True, help="the repository root")
    parser.add_argument("--config", help="server config (default: deploy/server.yaml)")
    parser.add_argument("--nginx", help="nginx binary (default: from PATH or /usr/sbin)")
    return parser


def parse_args(parser):
    args = parser.parse_args()
    args.config = args.config or os.path.join(args.source_dir, "deploy", "server.yaml")
    # The children run in the test's directory.
    for name in ("server", "client", "source_dir", "config"):
        setattr(args, name, os.path.abspath(getattr(args, name)))
    return args


def run_test(work_prefix, test):
    """Runs `test(work)` in a new temporary directory, which is removed if it passes and kept
    (and named) if it fails; returns the exit code."""
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, on_signal)
    work = tempfile.mkdtemp(prefix=work_prefix)
    started = time.monotonic()
    try:
        test(work)
    except TEST_ERRORS as error:
        print(f"FAILED: {error}\n(logs kept in {work})", file=sys.stderr)
        return 1
    shutil.rmtree(work, ignore_errors=True)
    print(f"passed in {time.monotonic() - started:.1f} s")
    return 0
