#!/usr/bin/env python3
"""The deployment of deploy/compose without Docker, all on loopback: two real hivt-server
replicas behind a real nginx (Debian's) with deploy/compose's gRPC proxy settings, scraped by a
real Prometheus. Checks that load through nginx reaches both replicas, that Prometheus scrapes
both and can answer every query of the Grafana dashboard, that killing a replica under load
costs the client only UNAVAILABLE answers for a short window after which the survivor takes
all calls, and that the survivor drains cleanly on SIGTERM."""

import json
import os
import signal
import subprocess
import sys
import time
import urllib.parse

from loopback_deployment import (
    START_TIMEOUT_S, Deployment, Failure, argument_parser, die_with_parent, expect_drained,
    find_binary, free_port, http_get, kill, parse_args, parse_bench, run_test, start_nginx,
    start_replicas, tail)

# Client errors a replica's death may cause: calls it had accepted and did not answer.
RETRIABLE_CODES = {"UNAVAILABLE"}
# From the kill to the last failed call. In-flight calls fail at once (the kernel resets the
# dead process's connections); the bound leaves room for a loaded 2-core ASan machine.
FAILOVER_WINDOW_S = 5.0
CALLERS = 4
SCRAPE_TIMEOUT_S = 30.0
# Constant velocity: what is checked is the balancing, scraping and failover, which need many
# calls within seconds, more than the bundled HiVT answers on the ASan build.
REPLICA_FLAGS = ("--predictor", "constant_velocity")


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
    kill(victim.process)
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
    with Deployment(args, work) as deployment:
        replicas = start_replicas(deployment, ["replica-a", "replica-b"], REPLICA_FLAGS)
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


def main():
    parser = argument_parser(__doc__)
    parser.add_argument("--prometheus", help="prometheus binary (default: from PATH)")
    args = parse_args(parser)

    def test(work):
        args.nginx = find_binary("nginx", args.nginx)
        args.prometheus = find_binary("prometheus", args.prometheus)
        run(args, work)

    return run_test("hivt-deploy-", test)


if __name__ == "__main__":
    sys.exit(main())
