#!/usr/bin/env python3
"""Static checks of docker/, deploy/compose and deploy/k8s with the Debian tools there are
(yamllint, promtool, nginx -t) and with the real binaries: the flags and configs the images and
manifests pass are accepted by hivt-server, ports and probes agree with them, drain times fit
the grace periods, and docker/runtime-packages.txt provides every library the binaries load.
No Docker daemon or cluster is needed; docs/deployment.md lists what is left unchecked."""

import argparse
import fnmatch
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile

try:
    import yaml
except ImportError:
    sys.exit("python3-yaml is missing: install it (scripts/debian-packages.txt lists it)")

from loopback_deployment import (
    GRPC_PORT, Failure, compose_nginx_path, loopback_nginx_config, upstream_server_names)

METRICS_PORT = 9464
REGION_AFFINITY_CONFIG = "nginx-region-affinity.conf"
REGION_AFFINITY_COMPOSE = "compose.region-affinity.yaml"
# The compose nginx configs: round robin, and the region-affinity variant.
NGINX_CONFIGS = ("nginx.conf", REGION_AFFINITY_CONFIG)
# docker/healthcheck.sh in the images.
HEALTHCHECK_BINARY = "hivt-healthcheck"
# Sanitizer runtimes are in the ci build only, never in the release images.
SANITIZER_LIBRARIES = re.compile(r"^lib(asan|ubsan|tsan|lsan)\.so")
YAMLLINT_CONFIG = ("{extends: default, rules: {line-length: {max: 100}, "
                   "document-start: disable}}")


class Checks:
    def __init__(self, args):
        self.args = args
        self.root = args.source_dir
        self.failures = []
        self.configs = {}  # (config text, flags) -> --print-config run; each run loads libtorch
        self.env = dict(os.environ)
        self.env["ASAN_OPTIONS"] = "detect_leaks=0:" + self.env.get("ASAN_OPTIONS", "")

    def path(self, *parts):
        return os.path.join(self.root, *parts)

    def fail(self, where, message):
        self.failures.append(f"{where}: {message}")

    def tool(self, name, package):
        found = shutil.which(name) or shutil.which(name, path="/usr/sbin:/usr/bin")
        if not found:
            self.fail(name, f"not installed (Debian package {package}, in "
                      "scripts/debian-packages.txt)")
        return found

    def run(self, argv, **kwargs):
        return subprocess.run(argv, capture_output=True, text=True, env=self.env, timeout=60,
                              **kwargs)

    def effective_config(self, where, config_path, flags=()):
        """hivt-server's own reading of a config and flags (--print-config), or None."""
        with open(config_path) as f:
            key = (f.read(), tuple(flags))
        if key not in self.configs:
            self.configs[key] = self.run(
                [self.args.server, "--config", config_path, *flags, "--print-config"])
        result = self.configs[key]
        if result.returncode != 0:
            self.fail(where, f"hivt-server rejects it: {result.stderr.strip()}")
            return None
        return yaml.safe_load(result.stdout)


def lint_yaml(checks):
    yamllint = checks.tool("yamllint", "yamllint")
    if not yamllint:
        return
    files = sorted(glob.glob(checks.path("deploy", "compose", "**", "*.y*ml"), recursive=True)
                   + glob.glob(checks.path("deploy", "k8s", "*.y*ml")))
    result = checks.run([yamllint, "--strict", "-d", YAMLLINT_CONFIG, *files])
    if result.returncode != 0:
        checks.fail("yamllint", result.stdout + result.stderr)


def check_prometheus_configs(checks):
    promtool = checks.tool("promtool", "prometheus")
    if not promtool:
        return
    for config in ("deploy/compose/prometheus.yml", "deploy/k8s/prometheus-scrape.yml"):
        result = checks.run([promtool, "check", "config", checks.path(config)])
        if result.returncode != 0:
            checks.fail(config, result.stdout + result.stderr)


def check_nginx_config(checks):
    nginx = checks.tool("nginx", "nginx")
    if not nginx:
        return
    with open(compose_nginx_path(checks.root, "grpc_proxy.conf")) as f:
        proxy = f.read()
    size = re.search(r"client_max_body_size\s+(\d+)m;", proxy)
    defaults = checks.effective_config("deploy/server.yaml", checks.path("deploy", "server.yaml"))
    limit = defaults["server"]["max_message_bytes"] if defaults else None
    if not size or (limit and int(size.group(1)) << 20 != limit):
        checks.fail("grpc_proxy.conf", "client_max_body_size differs from max_message_bytes")
    with tempfile.TemporaryDirectory() as work:
        for name in NGINX_CONFIGS:
            where = f"deploy/compose/nginx/{name}"
            # The replicas' names resolve inside compose only, and the pid and temp paths of the
            # official image may be someone else's here: as the loopback tests run it.
            with open(compose_nginx_path(checks.root, name)) as f:
                servers = upstream_server_names(f.read())
            prefix = os.path.join(work, name)
            os.makedirs(prefix)
            try:
                config = loopback_nginx_config(
                    checks.root, name, prefix, f"127.0.0.1:{GRPC_PORT}",
                    [f"127.0.0.1:{GRPC_PORT + 1 + i}" for i in range(len(servers))])
            except Failure as error:
                checks.fail(where, str(error))
                continue
            path = os.path.join(prefix, "nginx.conf")
            with open(path, "w") as f:
                f.write(config)
            result = checks.run([nginx, "-t", "-p", prefix, "-c", path, "-e",
                                 os.path.join(prefix, "error.log")])
            if result.returncode != 0:
                checks.fail(where, result.stderr)


def dockerfile_instructions(path):
    """(keyword, arguments) per instruction, continuation lines joined."""
    instructions, pending = [], ""
    with open(path) as f:
        for line in f:
            stripped = line.strip()
            if not pending and (not stripped or stripped.startswith("#")):
                continue
            if stripped.endswith("\\"):
                pending += stripped[:-1] + " "
                continue
            keyword, _, rest = (pending + stripped).partition(" ")
            instructions.append((keyword.upper(), rest.strip()))
            pending = ""
    return instructions


def dockerignored(checks, relative):
    """Whether .dockerignore keeps `relative` (a path from the root) out of the build context."""
    with open(checks.path(".dockerignore")) as f:
        patterns = [p.strip() for p in f if p.strip() and not p.startswith("#")]
    parts = relative.split("/")
    prefixes = ["/".join(parts[:i + 1]) for i in range(len(parts))]
    for pattern in patterns:
        if pattern.startswith("**/"):
            if any(fnmatch.fnmatch(part, pattern[3:]) for part in parts):
                return True
        elif any(fnmatch.fnmatch(prefix, pattern) for prefix in prefixes):
            return True
    return False


def check_dockerfile(checks, name):
    where = f"docker/{name}"
    instructions = dockerfile_instructions(checks.path("docker", name))
    known = {"FROM", "ARG", "ENV", "RUN", "COPY", "WORKDIR", "USER", "EXPOSE", "HEALTHCHECK",
             "ENTRYPOINT", "CMD", "LABEL"}
    for keyword, rest in instructions:
        if keyword not in known:
            checks.fail(where, f"unknown instruction {keyword}")
        if keyword == "COPY" and not rest.startswith("--from"):
            *sources, _ = rest.split()
            for source in sources:
                matches = glob.glob(checks.path(source))
                if not matches:
                    checks.fail(where, f"COPY {source}: nothing in the repository matches")
                for match in matches:
                    if dockerignored(checks, os.path.relpath(match, checks.root)):
                        checks.fail(where, f"COPY {source}: excluded by .dockerignore")
    # The embedded defaults load models/ and data/osm/ from HIVT_ASSETS_DIR: the image sets it
    # and copies both there, or its server would look for them in the build stage's /src.
    assets = [m for keyword, rest in instructions if keyword == "RUN"
              for m in re.findall(r"-DHIVT_ASSETS_DIR=(\S+)", rest)]
    copies = {tuple(rest.split()) for keyword, rest in instructions if keyword == "COPY"}
    if len(assets) != 1:
        checks.fail(where, "the build should set -DHIVT_ASSETS_DIR once")
    else:
        for asset in ("models", "data"):
            if (f"{asset}/", f"{assets[0]}/{asset}/") not in copies:
                checks.fail(where, f"COPY {asset}/ {assets[0]}/{asset}/ missing (HIVT_ASSETS_DIR)")
    last = {keyword: rest for keyword, rest in instructions}
    if sorted(last.get("EXPOSE", "").split()) != sorted([str(GRPC_PORT), str(METRICS_PORT)]):
        checks.fail(where, f"EXPOSE should be {GRPC_PORT} {METRICS_PORT}")
    if not re.fullmatch(r"\d+:\d+", last.get("USER", "")) or last["USER"].startswith("0:"):
        checks.fail(where, "USER should be a numeric non-root uid:gid")
    if json.loads(last.get("ENTRYPOINT", "[]")) != ["hivt-server"]:
        checks.fail(where, "ENTRYPOINT should be hivt-server")
    command = json.loads(last.get("CMD", "[]"))
    config_in_image = {"/etc/hivt/server.yaml": checks.path("docker", "server.yaml")}
    flags = [config_in_image.get(arg, arg) for arg in command]
    effective = checks.effective_config(f"{where} CMD", flags[1], flags[2:]) \
        if flags[:1] == ["--config"] else None
    if effective and (effective["server"]["listen"] != f"0.0.0.0:{GRPC_PORT}"
                      or effective["server"]["metrics_listen"] != f"0.0.0.0:{METRICS_PORT}"):
        checks.fail(where, f"CMD should listen on 0.0.0.0:{GRPC_PORT} and 0.0.0.0:{METRICS_PORT}")
    health = last.get("HEALTHCHECK", "")
    health_command = json.loads(health.partition("CMD")[2].strip() or "[]")
    # The health check follows the port the server serves on: docker/healthcheck.sh, installed
    # as hivt-healthcheck, reads it from the server's command line or config and runs
    # hivt-client health there (tests/deploy/image_test.py runs it in the built image).
    if health_command[:1] != [HEALTHCHECK_BINARY] or \
            ("docker/healthcheck.sh", f"/usr/local/bin/{HEALTHCHECK_BINARY}") not in copies:
        checks.fail(where, f"HEALTHCHECK should run {HEALTHCHECK_BINARY} (docker/healthcheck.sh "
                    f"copied to /usr/local/bin/{HEALTHCHECK_BINARY})")
    return health_command


def check_healthcheck_script(checks):
    """docker/healthcheck.sh: executable (COPY keeps the mode), valid sh, and it ends in
    hivt-client health with the address it found and the arguments it was given."""
    where = "docker/healthcheck.sh"
    path = checks.path("docker", "healthcheck.sh")
    if not os.access(path, os.X_OK):
        checks.fail(where, "not executable: the image would copy it without the x bit")
    result = checks.run(["sh", "-n", path])
    if result.returncode != 0:
        checks.fail(where, f"sh -n: {result.stderr.strip()}")
    with open(path) as f:
        script = f.read()
    if 'exec hivt-client health --target "$host:$port" "$@"' not in script:
        checks.fail(where, "should exec hivt-client health --target HOST:PORT with its arguments")
    # Where nothing names an address, the probe uses the server's default port.
    with tempfile.TemporaryDirectory() as work:
        fake = os.path.join(work, "hivt-client")
        with open(fake, "w") as f:
            f.write('#!/bin/sh\necho "$@"\n')
        os.chmod(fake, 0o755)
        env = dict(checks.env, PATH=f"{work}:{os.environ.get('PATH', '')}")
        for given, want in ((f"0.0.0.0:{GRPC_PORT + 7}", f"127.0.0.1:{GRPC_PORT + 7}"),
                            ("[::]:7001", "[::1]:7001"), ("127.0.0.2:7002", "127.0.0.2:7002")):
            env["HIVT_HEALTH_TARGET"] = given
            out = subprocess.run(["sh", path, "--timeout", "3"], capture_output=True, text=True,
                                 env=env, timeout=30).stdout.split()
            if out != ["health", "--target", want, "--timeout", "3"]:
                checks.fail(where, f"HIVT_HEALTH_TARGET={given}: ran hivt-client {out}, "
                            f"want health --target {want} --timeout 3")


def check_runtime_packages(checks):
    """Every library the binaries load directly comes from a package the images install."""
    with open(checks.path("docker", "runtime-packages.txt")) as f:
        listed = {line.split("#")[0].strip() for line in f} - {""}
    if not shutil.which("dpkg"):
        checks.fail("runtime-packages.txt", "dpkg missing: cannot check (Debian only)")
        return
    libraries = {}  # library -> (binary, resolved path)
    for binary in (checks.args.server, checks.args.client):
        needed = re.findall(r"\(NEEDED\).*\[(.+)\]",
                            checks.run(["readelf", "-d", binary]).stdout)
        ldd = checks.run(["ldd", binary]).stdout
        resolved = dict(re.findall(r"^\s*(\S+) => (\S+)", ldd, re.M))
        # The dynamic loader (NEEDED by code using thread-local storage, as libgomp's users)
        # is listed by its path alone.
        resolved.update((os.path.basename(path), path)
                        for path in re.findall(r"^\s*(/\S+) \(0x", ldd, re.M))
        for library in needed:
            if SANITIZER_LIBRARIES.match(library):
                continue
            if library not in resolved:
                checks.fail("runtime-packages.txt", f"{library} of {binary} not found by ldd")
                continue
            libraries[library] = (binary, resolved[library])
    # Merged /usr: dpkg may have recorded the path with or without /usr, or the symlink.
    candidates = {}
    for library, (_, location) in libraries.items():
        real = os.path.realpath(location)
        for candidate in (real, real.replace("/usr/lib/", "/lib/", 1), location):
            candidates.setdefault(candidate, library)
    owners = {}
    for line in checks.run(["dpkg", "-S", *candidates]).stdout.splitlines():
        package, _, path = line.partition(": ")
        if path in candidates:
            owners.setdefault(candidates[path], package.split(":")[0])
    for library, (binary, location) in sorted(libraries.items()):
        owner = owners.get(library)
        if owner is None:
            checks.fail("runtime-packages.txt", f"no Debian package owns {location} ({binary})")
        elif owner not in listed:
            checks.fail("docker/runtime-packages.txt", f"{owner} (for {library}) is missing")


def load_yaml_documents(path):
    with open(path) as f:
        return [d for d in yaml.safe_load_all(f) if d]


def check_compose(checks, image_healthcheck):
    where = "deploy/compose/compose.yaml"
    compose_dir = checks.path("deploy", "compose")
    compose = load_yaml_documents(os.path.join(compose_dir, "compose.yaml"))[0]
    services = compose.get("services", {})
    for name in ("hivt", "lb", "prometheus", "grafana"):
        if name not in services:
            checks.fail(where, f"no service {name}")
    for name, service in services.items():
        for volume in service.get("volumes", []):
            source = volume.split(":")[0]
            if not os.path.exists(os.path.join(compose_dir, source)):
                checks.fail(where, f"{name}: volume source {source} does not exist")
    hivt = services.get("hivt", {})
    dockerfile = os.path.join(compose_dir, hivt.get("build", {}).get("context", "."),
                              hivt.get("build", {}).get("dockerfile", "Dockerfile"))
    if not os.path.exists(dockerfile):
        checks.fail(where, f"hivt: {dockerfile} does not exist")
    if hivt.get("healthcheck", {}).get("test") != ["CMD", *image_healthcheck]:
        checks.fail(where, "hivt: healthcheck differs from docker/Dockerfile's HEALTHCHECK")
    effective = checks.effective_config("docker/server.yaml", checks.path("docker", "server.yaml"))
    grace = re.fullmatch(r"(\d+)s", str(hivt.get("stop_grace_period", "")))
    if effective and (not grace or int(grace.group(1)) <= effective["server"]["drain_timeout_s"]):
        checks.fail(where, "hivt: stop_grace_period must exceed server.drain_timeout_s")
    if str(GRPC_PORT) not in hivt.get("expose", []) or str(METRICS_PORT) not in hivt.get(
            "expose", []):
        checks.fail(where, f"hivt: should expose {GRPC_PORT} and {METRICS_PORT}")
    with open(os.path.join(compose_dir, "prometheus.yml")) as f:
        prometheus = yaml.safe_load(f)
    ports = [sd.get("port") for job in prometheus["scrape_configs"]
             for sd in job.get("dns_sd_configs", []) if "hivt" in sd.get("names", [])]
    if ports != [METRICS_PORT]:
        checks.fail("deploy/compose/prometheus.yml", f"should scrape hivt on {METRICS_PORT}")
    with open(os.path.join(compose_dir, "grafana", "dashboards", "hivt.json")) as f:
        dashboard = json.load(f)
    with open(os.path.join(compose_dir, "grafana", "provisioning", "datasources",
                           "prometheus.yaml")) as f:
        uid = yaml.safe_load(f)["datasources"][0]["uid"]
    for panel in dashboard["panels"]:
        if panel["type"] != "row" and panel.get("datasource", {}).get("uid") != uid:
            checks.fail("hivt.json", f"panel {panel['title']!r} names another datasource")


def check_region_affinity(checks):
    """The region-affinity variant names compose.yaml's replicas one by one, and its compose
    override puts it where the lb service reads nginx.conf."""
    compose_dir = checks.path("deploy", "compose")
    compose = load_yaml_documents(os.path.join(compose_dir, "compose.yaml"))[0]
    default = re.fullmatch(r"\$\{HIVT_REPLICAS:-(\d+)\}",
                           str(compose["services"]["hivt"]["deploy"]["replicas"]))
    if not default:
        checks.fail("deploy/compose/compose.yaml", "hivt: replicas is not ${HIVT_REPLICAS:-N}")
        return
    # Compose names a service's containers PROJECT-SERVICE-N.
    containers = [f"{compose['name']}-hivt-{n}:{GRPC_PORT}"
                  for n in range(1, int(default.group(1)) + 1)]
    with open(compose_nginx_path(checks.root, REGION_AFFINITY_CONFIG)) as f:
        servers = upstream_server_names(f.read())
    if servers != containers:
        checks.fail(f"deploy/compose/nginx/{REGION_AFFINITY_CONFIG}",
                    f"lists {servers}; compose.yaml's default replicas are {containers}")
    override = load_yaml_documents(os.path.join(compose_dir, REGION_AFFINITY_COMPOSE))[0]
    where = f"deploy/compose/{REGION_AFFINITY_COMPOSE}"
    mounts = [v.split(":") for v in override["services"]["lb"]["volumes"]]
    base_targets = [v.split(":")[1] for v in compose["services"]["lb"]["volumes"]]
    wanted = [f"./nginx/{REGION_AFFINITY_CONFIG}", "/etc/nginx/nginx.conf", "ro"]
    if mounts != [wanted]:
        checks.fail(where, f"lb: volumes {mounts}; want only {':'.join(wanted)}")
    elif wanted[1] not in base_targets:
        checks.fail(where, f"lb: compose.yaml mounts nothing at {wanted[1]} to replace")


def by_kind(documents):
    found = {}
    for document in documents:
        found.setdefault(document["kind"], []).append(document)
    return found


def check_kubernetes(checks, dockerfile_user):
    where = "deploy/k8s"
    k8s = checks.path("deploy", "k8s")
    kustomization = load_yaml_documents(os.path.join(k8s, "kustomization.yaml"))[0]
    documents = []
    for resource in kustomization["resources"] + ["ingress.yaml"]:
        if not os.path.exists(os.path.join(k8s, resource)):
            checks.fail(where, f"kustomization resource {resource} does not exist")
            continue
        documents += load_yaml_documents(os.path.join(k8s, resource))
    kinds = by_kind(documents)
    deployment = kinds["Deployment"][0]
    pod = deployment["spec"]["template"]
    labels = pod["metadata"]["labels"]
    container = pod["spec"]["containers"][0]
    if deployment["spec"]["selector"]["matchLabels"] != labels:
        checks.fail(where, "Deployment selector differs from the pod labels")
    if container["image"] not in [i["name"] for i in kustomization.get("images", [])]:
        checks.fail(where, "the container image is not in kustomization images")

    config_map = kinds["ConfigMap"][0]
    mount = next((m for m in container["volumeMounts"] if m["name"] == "config"), None)
    config_volume = next(v for v in pod["spec"]["volumes"] if v["name"] == "config")
    if config_volume["configMap"]["name"] != config_map["metadata"]["name"] or not mount:
        checks.fail(where, "the config volume does not mount the ConfigMap")
    with tempfile.TemporaryDirectory() as work:
        for key, text in config_map["data"].items():
            with open(os.path.join(work, key), "w") as f:
                f.write(text)
        # The container's arguments, with the ConfigMap where the pod mounts it.
        flags = [arg.replace(mount["mountPath"], work) if mount else arg
                 for arg in container["args"]]
        flags = [part for arg in flags for part in arg.split("=", 1)]
        effective = checks.effective_config(f"{where} Deployment args", flags[1], flags[2:]) \
            if flags[:1] == ["--config"] else None
    if not effective:
        checks.fail(where, "the container args should start with --config")
        return
    ports = {p["name"]: p["containerPort"] for p in container["ports"]}
    if effective["server"]["listen"] != f"0.0.0.0:{ports.get('grpc')}" or \
            effective["server"]["metrics_listen"] != f"0.0.0.0:{ports.get('metrics')}":
        checks.fail(where, f"listen addresses {effective['server']} differ from ports {ports}")
    for probe in ("startupProbe", "readinessProbe", "livenessProbe"):
        if container.get(probe, {}).get("grpc", {}).get("port") != ports.get("grpc"):
            checks.fail(where, f"{probe} should be a gRPC health probe on the grpc port")
    pre_stop = container["lifecycle"]["preStop"]["exec"]["command"]
    sleep_s = int(pre_stop[1]) if pre_stop[:1] == ["sleep"] else 0
    grace = pod["spec"]["terminationGracePeriodSeconds"]
    if sleep_s + effective["server"]["drain_timeout_s"] >= grace:
        checks.fail(where, f"preStop sleep {sleep_s} s + drain_timeout_s "
                    f"{effective['server']['drain_timeout_s']} s must stay below "
                    f"terminationGracePeriodSeconds {grace}")
    liveness = container["livenessProbe"]
    if liveness["periodSeconds"] * liveness["failureThreshold"] <= \
            effective["server"]["drain_timeout_s"]:
        checks.fail(where, "the liveness probe would restart a draining pod")
    batching = effective["batching"]
    cpu = float(str(container["resources"]["requests"]["cpu"]).rstrip("m")) / (
        1000 if str(container["resources"]["requests"]["cpu"]).endswith("m") else 1)
    if batching["workers"] * batching["intra_op_threads"] != cpu:
        checks.fail(where, "workers x intra_op_threads should equal the CPU request")
    user = pod["spec"]["securityContext"]
    if f"{user['runAsUser']}:{user['runAsGroup']}" != dockerfile_user:
        checks.fail(where, f"runAsUser:runAsGroup differ from the image's USER {dockerfile_user}")

    for service in kinds["Service"]:
        name = service["metadata"]["name"]
        if service["spec"]["selector"] != labels:
            checks.fail(where, f"Service {name} selects other pods")
        for port in service["spec"]["ports"]:
            if port["targetPort"] not in ports:
                checks.fail(where, f"Service {name} targets unknown port {port['targetPort']}")
    services = {s["metadata"]["name"]: s for s in kinds["Service"]}
    if not any(s["spec"].get("clusterIP") == "None" and s["spec"]["ports"][0]["targetPort"]
               == "grpc" for s in services.values()):
        checks.fail(where, "no headless Service for client-side round robin")
    hpa = kinds["HorizontalPodAutoscaler"][0]["spec"]["scaleTargetRef"]
    if hpa["name"] != deployment["metadata"]["name"]:
        checks.fail(where, "the HPA scales another Deployment")
    if kinds["PodDisruptionBudget"][0]["spec"]["selector"]["matchLabels"] != labels:
        checks.fail(where, "the PodDisruptionBudget selects other pods")
    for rule in kinds["Ingress"][0]["spec"]["rules"]:
        for path in rule["http"]["paths"]:
            backend = path["backend"]["service"]
            if backend["name"] not in services:
                checks.fail(where, f"the Ingress routes to unknown Service {backend['name']}")
    with open(os.path.join(k8s, "prometheus-scrape.yml")) as f:
        scrape = yaml.safe_load(f)
    for job in scrape["scrape_configs"]:
        for sd in job["dns_sd_configs"]:
            service = sd["names"][0].split(".")[0]
            if service not in services or sd["port"] != ports["metrics"]:
                checks.fail("prometheus-scrape.yml", f"{sd['names'][0]}:{sd['port']} is not "
                            "a metrics Service port")


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--server", required=True, help="hivt-server binary")
    parser.add_argument("--client", required=True, help="hivt-client binary")
    parser.add_argument("--source-dir", required=True, help="the repository root")
    args = parser.parse_args()
    checks = Checks(args)
    image = {}

    def dockerfile():
        image["healthcheck"] = check_dockerfile(checks, "Dockerfile")
        image["user"] = dict(dockerfile_instructions(checks.path("docker", "Dockerfile")))["USER"]

    steps = [lambda: lint_yaml(checks), lambda: check_prometheus_configs(checks),
             lambda: check_nginx_config(checks), dockerfile,
             lambda: check_dockerfile(checks, "Dockerfile.cuda"),
             lambda: check_runtime_packages(checks), lambda: check_healthcheck_script(checks),
             lambda: check_compose(checks, image.get("healthcheck", [])),
             lambda: check_region_affinity(checks),
             lambda: check_kubernetes(checks, image.get("user", ""))]
    for step in steps:
        try:
            step()
        except (OSError, ValueError, KeyError, IndexError, StopIteration, TypeError,
                yaml.YAMLError) as error:  # a file missing, malformed or without a field
            checks.fail("structure", f"{type(error).__name__}: {error}")
    if checks.failures:
        print("FAILED:\n" + "\n".join(checks.failures), file=sys.stderr)
        return 1
    print("docker/, deploy/compose and deploy/k8s: all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
