#!/usr/bin/env python3
"""The built image (scripts/build-image.sh), started from its own filesystem as a container
runtime would start it, without one: podman cannot run containers on every machine (cgroups),
so the image's root is mounted (`podman image mount`, read-only) and its entrypoint and command
run inside it with chroot, in a mount and PID namespace of their own (`unshare`): the image's
user, working directory and environment, a tmpfs on /tmp, /proc, /sys and a minimal /dev, and
the host's loopback (the ports are moved off 50051/9464 by the command line's --listen flags,
as `docker run ... hivt-serve --listen ...` would). `docker exec` is nsenter into those
namespaces.

Checks:
  facts: size <= 1.5 GB; no compiler and no -dev package installed; runs as 10001:10001 and
    nothing in the image is writable by that user but /tmp; the assets the embedded defaults
    load (--print-config) lie under HIVT_ASSETS_DIR and are the repository's files.
  one replica: the image's HEALTHCHECK command reports healthy (and fails against a port
    nobody serves); a forecast on a bundled scene from the image's hivt-client; /metrics.
  two replicas behind deploy/compose's nginx (tests/deploy/load_balancer_test.py's setup): a
    forecast through nginx, and calls reaching both; SIGTERM drains and exits 0.
Every wait polls with a deadline; every process dies with the script and is stopped at the end.
"""

import argparse
import hashlib
import json
import os
import re
import signal
import stat
import subprocess
import sys
import tempfile
import time
import urllib.request

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import loopback_deployment as lb  # noqa: E402  (nginx setup and process handling)

MAX_IMAGE_BYTES = 1_500_000_000
USER = "10001:10001"
# Writable by the image's user: the container's scratch space, a tmpfs at run time.
WRITABLE_ALLOWED = ("/tmp",)
# Packages a runtime image must not carry: compilers, linkers and headers.
COMPILER_PACKAGES = re.compile(
    r"^(gcc|g\+\+|cpp|clang|llvm|binutils|cc|c\+\+|gfortran|libtool|make|cmake|ninja-build)"
    r"(-[0-9.]+)?(-x86-64-linux-gnu)?$")
COMPILER_BINARIES = ("cc", "c++", "gcc", "g++", "clang", "clang++", "ld", "as", "cpp")
START_TIMEOUT_S = 120.0
HEALTH_TIMEOUT_S = 120.0

# PID 1 of the new mount and PID namespaces, as root: the run-time mounts over the read-only
# image root, then the entrypoint as the image's user, in its working directory with its
# environment, as its only child (like `docker run --init`). It stays root and keeps unshare's
# parent-death signal (a change of user would clear it), so when the test dies, unshare and it
# die and the kernel kills the namespace, server included. $1 root, $2 uid, $3 gid, $4 workdir,
# then the environment's assignments and the command.
CONTAINER_INIT = r"""
set -eu
root=$1 uid=$2 gid=$3 workdir=$4
shift 4
mount -t proc -o nosuid,nodev,noexec proc "$root/proc"
mount -t sysfs -o ro,nosuid,nodev,noexec sysfs "$root/sys"
mount -t tmpfs -o mode=1777,nosuid,nodev tmpfs "$root/tmp"
mount -t tmpfs -o mode=755,nosuid tmpfs "$root/dev"
for node in null zero full random urandom tty; do
  touch "$root/dev/$node"
  mount --bind "/dev/$node" "$root/dev/$node"
done
mkdir "$root/dev/shm"
mount -t tmpfs -o mode=1777,nosuid,nodev tmpfs "$root/dev/shm"
set +e
chroot --userspec="$uid:$gid" --groups="$gid" "$root" /usr/bin/env -i -C "$workdir" "$@"
exit $?
"""


class Failure(Exception):
    pass


def podman(*argv, timeout=120):
    result = subprocess.run(["podman", *argv], capture_output=True, text=True, timeout=timeout)
    if result.returncode != 0:
        raise Failure(f"podman {' '.join(argv)}: {result.stderr.strip()}")
    return result.stdout


def sha256(path):
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class Image:
    """The image's config (podman image inspect) and its root, mounted read-only."""

    def __init__(self, reference):
        self.reference = reference
        inspect = json.loads(podman("image", "inspect", reference))[0]
        config = inspect.get("Config") or {}
        self.size = int(inspect["Size"])
        self.user = config.get("User", "")
        self.workdir = config.get("WorkingDir") or "/"
        self.env = config.get("Env") or []
        self.entrypoint = config.get("Entrypoint") or []
        self.cmd = config.get("Cmd") or []
        self.healthcheck = (inspect.get("Healthcheck") or inspect.get("HealthCheck")
                            or config.get("Healthcheck") or {}).get("Test") or []
        self.root = None

    def mount(self):
        self.root = podman("image", "mount", self.reference).strip()
        if not os.path.isdir(self.root):
            raise Failure(f"podman image mount gave {self.root!r}")

    def unmount(self):
        if self.root:
            # --force: also a mount left by an earlier run that was killed.
            subprocess.run(["podman", "image", "unmount", "--force", self.reference],
                           capture_output=True)
            self.root = None

    def path(self, inside):
        return os.path.join(self.root, inside.lstrip("/"))

    def env_value(self, name):
        for entry in self.env:
            key, _, value = entry.partition("=")
            if key == name:
                return value
        return None

    def uid_gid(self):
        uid, _, gid = self.user.partition(":")
        if not uid.isdigit() or not gid.isdigit():
            raise Failure(f"USER {self.user!r}: should be numeric uid:gid")
        return int(uid), int(gid)

    def home(self):
        uid = self.uid_gid()[0]
        with open(self.path("/etc/passwd")) as f:
            for line in f:
                fields = line.rstrip("\n").split(":")
                if len(fields) > 5 and fields[2] == str(uid):
                    return fields[5]
        return "/"

    def process_env(self):
        env = list(self.env)
        if self.env_value("HOME") is None:
            env.append(f"HOME={self.home()}")
        if self.env_value("PATH") is None:
            env.append("PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin")
        return env

    def run_argv(self, command):
        """`docker run IMAGE` with command (the image's Cmd when None): a new container."""
        uid, gid = self.uid_gid()
        argv = self.entrypoint + (self.cmd if command is None else command)
        return ["unshare", "--mount", "--pid", "--fork", "--kill-child", "--", "/bin/sh", "-c",
                CONTAINER_INIT, "container-init", self.root, str(uid), str(gid), self.workdir,
                *self.process_env(), *argv]


def children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(child) for child in f.read().split()]
    except OSError:
        return []


class Container:
    """One started image: the unshare process, and the entrypoint's host PID inside it."""

    def __init__(self, deployment, image, name, command=None):
        self.image = image
        self.name = name
        self.process, self.log = deployment.start(name, image.run_argv(command))
        deployment.containers.append(self)
        self.listen = self.metrics = None
        self._pid = None

    def pid(self):
        """The entrypoint's PID on the host (the child of the container's init), once it
        runs."""
        if self._pid is None:
            for init in children(self.process.pid):
                entrypoint = children(init)
                if entrypoint:
                    self._pid = entrypoint[0]
        return self._pid

    def exec_argv(self, argv, env=()):
        """`docker exec`: argv in the container's namespaces, root and working directory, as
        the image's user with the image's environment (plus env)."""
        uid, gid = self.image.uid_gid()
        return ["nsenter", f"--target={self.pid()}", "--mount", "--pid", "--root",
                f"--wdns={self.image.workdir}", f"--setuid={uid}", f"--setgid={gid}", "--",
                "/usr/bin/env", "-i", *self.image.process_env(), *env, *argv]

    def exec(self, argv, env=(), timeout=60.0):
        return subprocess.run(self.exec_argv(argv, env), capture_output=True, text=True,
                              timeout=timeout, preexec_fn=lb.die_with_parent)

    def read_ports(self):
        with open(self.log, errors="replace") as f:
            found = re.search(r"server_started listen=(\S+) metrics=(\S+)", f.read())
        if found:
            self.listen, self.metrics = found.group(1), found.group(2)
        return found is not None and self.pid() is not None

    def healthcheck(self, env=()):
        test = self.image.healthcheck
        if test[:1] == ["CMD"]:
            argv = test[1:]
        elif test[:1] == ["CMD-SHELL"]:
            argv = ["/bin/sh", "-c", test[1]]
        else:
            raise Failure(f"HEALTHCHECK {test}: expected CMD or CMD-SHELL")
        return self.exec(argv, env=env, timeout=30)

    def predict_calls(self):
        total = 0.0
        for line in lb.http_get(f"http://{self.metrics}/metrics").splitlines():
            found = re.match(r"hivt_requests_total\{([^}]*)\} (\S+)$", line)
            if found and 'method="Predict"' in found.group(1):
                total += float(found.group(2))
        return int(total)

    def stop(self):
        """SIGTERM to the entrypoint (`docker stop`): it must drain and exit 0."""
        if self.pid() is None:
            raise Failure(f"{self.name}: no entrypoint process to stop")
        os.kill(self.pid(), signal.SIGTERM)
        # unshare and the init exit with the entrypoint's status.
        lb.expect_drained(self.name, self.process, self.log)


class ImageDeployment(lb.Deployment):
    """The loopback tests' process handling, with hivt-client run inside a container."""

    def __init__(self, args, work):
        super().__init__(args, work)
        self.client_container = None

        self.containers = []

    def client(self, *argv, timeout=60.0):
        return self.client_container.exec(["hivt-client", *argv], timeout=timeout)

    def stop_all(self):
        # `docker stop`: SIGTERM to each entrypoint first; then the base class ends every
        # process (unshare last, which takes a container's namespace with it).
        for container in self.containers:
            pid = container.pid() if container.process.poll() is None else None
            if pid:
                try:
                    os.kill(pid, signal.SIGTERM)
                except OSError:
                    pass
        super().stop_all()


def loopback_command(image, listen, metrics):
    """The image's Cmd with its --listen and --metrics-listen values replaced."""
    command, replaced = list(image.cmd), set()
    for i, arg in enumerate(command[:-1]):
        if arg == "--listen":
            command[i + 1] = listen
            replaced.add(arg)
        elif arg == "--metrics-listen":
            command[i + 1] = metrics
            replaced.add(arg)
    if replaced != {"--listen", "--metrics-listen"}:
        raise Failure(f"CMD {image.cmd}: expected --listen and --metrics-listen")
    return command


def start_replica(deployment, image, name):
    """A container of the image on free loopback ports. Fixed ports, not port 0, since the
    HEALTHCHECK reads the port from the command line; one taken meanwhile by someone else
    makes the server exit, and it is tried again on others."""
    for attempt in range(3):
        listen, metrics = f"127.0.0.1:{lb.free_port()}", f"127.0.0.1:{lb.free_port()}"
        container = Container(deployment, image, f"{name}-{attempt}" if attempt else name,
                              loopback_command(image, listen, metrics))

        def started():
            if container.process.poll() is not None:
                return True
            return container.read_ports()

        deadline = time.monotonic() + START_TIMEOUT_S
        while not started() and time.monotonic() < deadline:
            time.sleep(0.1)
        if container.process.poll() is None:
            if not container.read_ports():
                raise Failure(f"{name}: no server_started within {START_TIMEOUT_S:.0f} s:\n"
                              f"{lb.tail(container.log)}")
            return container
        container.process.expected_exit = True
        if "address" not in lb.tail(container.log).lower():
            raise Failure(f"{name} exited {container.process.returncode}:\n"
                          f"{lb.tail(container.log)}")
    raise Failure(f"{name}: no free loopback ports in 3 tries:\n{lb.tail(container.log)}")


def wait_healthy(deployment, container):
    """The image's HEALTHCHECK command, polled as a runtime would (faster), until it passes."""
    last = []

    def healthy():
        result = container.healthcheck()
        last[:] = [result]
        return result.returncode == 0

    try:
        deployment.wait_for(f"{container.name}'s HEALTHCHECK {container.image.healthcheck}",
                            healthy, HEALTH_TIMEOUT_S)
    except Failure as error:
        raise Failure(f"{error}: {last[0].stdout}{last[0].stderr}" if last else str(error))


# ---------------------------------------------------------------------------------------------
def check_facts(image, source_dir, results):
    def fact(name, ok, detail):
        results.append((name, ok, detail))
        print(f"{'ok  ' if ok else 'FAIL'} {name}: {detail}")

    fact("size", image.size <= MAX_IMAGE_BYTES,
         f"{image.size / 1e9:.2f} GB (limit {MAX_IMAGE_BYTES / 1e9:.1f} GB)")

    installed = []
    with open(image.path("/var/lib/dpkg/status")) as f:
        for block in f.read().split("\n\n"):
            package = re.search(r"^Package: (\S+)", block, re.M)
            status = re.search(r"^Status: .* installed$", block, re.M)
            if package and status:
                installed.append(package.group(1))
    banned = sorted(p for p in installed if p.endswith("-dev") or COMPILER_PACKAGES.match(p))
    binaries = sorted(b for b in COMPILER_BINARIES
                      for d in ("/usr/bin", "/usr/local/bin")
                      if os.path.lexists(image.path(f"{d}/{b}")))
    fact("no toolchain", not banned and not binaries and len(installed) > 10,
         f"{len(installed)} packages; compilers or -dev: {banned or 'none'}; "
         f"compiler binaries: {binaries or 'none'}")

    fact("user", image.user == USER, f"USER {image.user!r} (want {USER})")
    uid, gid = image.uid_gid() if image.user.count(":") == 1 else (-1, -1)
    writable = []
    for directory, subdirs, files in os.walk(image.root):
        inside = "/" + os.path.relpath(directory, image.root).lstrip(".")
        if inside in ("/proc", "/sys", "/dev"):
            subdirs[:] = []
            continue
        if any(inside == a or inside.startswith(a + "/") for a in WRITABLE_ALLOWED):
            continue
        for name in [None] + files:
            path = directory if name is None else os.path.join(directory, name)
            st = os.lstat(path)
            if stat.S_ISLNK(st.st_mode):
                continue
            mode = st.st_mode
            if (st.st_uid == uid and mode & stat.S_IWUSR) or \
                    (st.st_gid == gid and mode & stat.S_IWGRP) or mode & stat.S_IWOTH:
                writable.append("/" + os.path.relpath(path, image.root))
    fact("read-only for the user", not writable,
         f"writable by {uid}:{gid} besides {', '.join(WRITABLE_ALLOWED)}: "
         f"{sorted(writable)[:10] or 'nothing'}")
    return results


def check_assets(deployment, image, source_dir, results):
    """The paths the embedded defaults load, from the image's own server: under the assets
    directory, present, and byte for byte the repository's models/ and data/osm/."""
    container = Container(deployment, image, "print-config",
                          ["--config", "/etc/hivt/server.yaml", "--print-config"])
    try:
        out, _ = container.process.communicate(timeout=START_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise Failure("hivt-server --print-config did not finish")
    container.process.expected_exit = True
    with open(container.log, errors="replace") as f:
        printed = f.read()
    if container.process.returncode != 0:
        raise Failure(f"hivt-server --print-config exited {container.process.returncode}:\n"
                      f"{printed}")
    # Every bundled asset path the effective config names: the card and weights of each model
    # directory (predictor.models) and the OSM regions.
    model_dirs = re.findall(r'^\s+(?:hd|osm|none): "(/[^"]+)"', printed, re.M)
    paths = sorted({f"{d}/{f}" for d in model_dirs for f in ("card.json", "weights.pt")}
                   | set(re.findall(r"(/[^\"\s]+\.(?:osm\.pbf|osm))(?=[\"\s]|$)", printed,
                                    re.M)))
    weights = [p for p in paths if "/models/" in p]
    regions = [p for p in paths if "/models/" not in p]
    problems = []
    assets_dirs = {os.path.commonpath([p.split("/models/")[0] for p in weights] or ["?"])}
    assets_dirs |= {p.split("/data/osm/")[0] for p in regions if "/data/osm/" in p}
    if len(assets_dirs) != 1 or not weights or not regions:
        problems.append(f"expected weights under <assets>/models and regions under "
                        f"<assets>/data/osm, found {paths}")
    else:
        assets = assets_dirs.pop()
        for path in paths:
            relative = os.path.relpath(path, assets)
            if not os.path.isfile(image.path(path)):
                problems.append(f"{path} missing from the image")
            elif not os.path.isfile(os.path.join(source_dir, relative)):
                problems.append(f"{path}: no {relative} in the repository")
            elif sha256(image.path(path)) != sha256(os.path.join(source_dir, relative)):
                problems.append(f"{path} differs from the repository's {relative}")
        # And nothing stale: the image's models/ and data/osm/ are the repository's.
        for tree in ("models", "data/osm"):
            ours = sorted(os.path.relpath(os.path.join(d, f), source_dir)
                          for d, _, fs in os.walk(os.path.join(source_dir, tree)) for f in fs)
            theirs = sorted(os.path.relpath(os.path.join(d, f), image.path(assets))
                            for d, _, fs in os.walk(image.path(f"{assets}/{tree}")) for f in fs)
            if ours != theirs:
                problems.append(f"{assets}/{tree} holds {len(theirs)} files, the repository's "
                                f"{tree} {len(ours)}: {sorted(set(ours) ^ set(theirs))[:5]}")
    ok = not problems
    detail = (f"{len(weights)} weights and {len(regions)} OSM regions under "
              f"{assets if ok else '?'}, as in the repository" if ok else "; ".join(problems))
    results.append(("assets", ok, detail))
    print(f"{'ok  ' if ok else 'FAIL'} assets: {detail}")


def forecast(container, target, scene):
    """A forecast from the image's hivt-client: the scene answered, every agent with
    trajectories of 60 points (6 s) whose probabilities add up to 1."""
    result = container.exec(["hivt-client", "predict", "--target", target, "--scene", scene,
                             "--timeout", "60", "--json"], timeout=90)
    if result.returncode != 0:
        raise Failure(f"hivt-client predict via {target} exited {result.returncode}:\n"
                      f"{result.stdout}{result.stderr}")
    try:
        answer = json.loads(result.stdout)["scenes"][0]
        agents = answer["agents"]
        trajectories = [t for a in agents for t in a["trajectories"]]
        total = [sum(t["probability"] for t in a["trajectories"]) for a in agents]
    except (ValueError, KeyError, IndexError, TypeError) as error:
        raise Failure(f"hivt-client predict via {target}: no forecast ({error}):\n"
                      f"{result.stdout[:2000]}")
    scene_id = os.path.basename(os.path.dirname(scene))
    if answer.get("scene_id") != scene_id or not agents or \
            any(len(t["points"]) != 60 for t in trajectories) or \
            any(abs(p - 1) > 1e-3 for p in total):
        raise Failure(f"hivt-client predict via {target}: unexpected forecast for {scene_id}: "
                      f"{result.stdout[:2000]}")
    return f"{len(agents)} agent(s), {len(trajectories)} trajectories of 60 points, " \
           f"map {answer.get('map_source_used')}"


def bundled_scene(image):
    scenes = sorted(d for d in os.listdir(image.path("/opt/hivt/data/scenes"))
                    if os.path.isfile(image.path(f"/opt/hivt/data/scenes/{d}/scenario.csv")))
    if not scenes:
        raise Failure("no bundled scene in /opt/hivt/data/scenes")
    return f"/opt/hivt/data/scenes/{scenes[0]}/scenario.csv"


def check_one_replica(deployment, image, results):
    replica = start_replica(deployment, image, "replica-a")
    deployment.client_container = replica
    wait_healthy(deployment, replica)
    # The probe is real: pointed at a port nobody serves, it fails.
    unserved = lb.free_port()
    negative = replica.healthcheck(env=[f"HIVT_HEALTH_TARGET=127.0.0.1:{unserved}"])
    if negative.returncode == 0:
        raise Failure(f"HEALTHCHECK passes against 127.0.0.1:{unserved}, where nothing serves")
    print(f"ok   healthcheck: {image.healthcheck} healthy on {replica.listen} "
          f"(fails on an unserved port)")
    scene = bundled_scene(image)
    print(f"ok   forecast from the image's hivt-client on {scene}: "
          f"{forecast(replica, replica.listen, scene)}")
    metrics = lb.http_get(f"http://{replica.metrics}/metrics")
    series = {line.split("{")[0].split(" ")[0] for line in metrics.splitlines()
              if line.startswith("hivt_")}
    if replica.predict_calls() < 1:
        raise Failure(f"/metrics on {replica.metrics}: no Predict counted")
    print(f"ok   /metrics on {replica.metrics}: {len(series)} hivt_ metric names, "
          f"{replica.predict_calls()} Predict call(s)")
    results.append(("one replica", True, "healthy, forecast, /metrics"))
    return replica


def check_behind_nginx(deployment, image, first, results):
    second = start_replica(deployment, image, "replica-b")
    wait_healthy(deployment, second)
    replicas = [first, second]
    target = lb.start_nginx(deployment, deployment.args.nginx, replicas)
    before = [r.predict_calls() for r in replicas]
    scene = bundled_scene(image)
    through = forecast(first, target, scene)
    # A few more calls, which nginx spreads per call over both replicas.
    bench = first.exec(["hivt-client", "bench", "--target", target, "--scenes",
                        "/opt/hivt/data/scenes", "--predict", "focal", "--mode", "closed",
                        "--concurrency", "2", "--requests", "8", "--warmup", "0", "--timeout",
                        "60", "--json", "--no-progress"], timeout=180)
    report = lb.parse_bench(bench.returncode, bench.stdout, bench.stderr)
    served = [r.predict_calls() - b for r, b in zip(replicas, before)]
    print(f"nginx {target}: a forecast ({through}), then {report['requests']} bench calls "
          f"{report['by_code']}; replicas answered {served}")
    if report["exit_code"] != 0 or set(report["by_code"]) != {"OK"}:
        raise Failure(f"bench through nginx: expected only OK, got {report['by_code']}")
    if sum(served) != report["requests"] + 1 or min(served) < 1:
        raise Failure(f"through nginx: replicas answered {served} of "
                      f"{report['requests'] + 1} calls; each should answer some")
    for replica in replicas:
        replica.stop()
    print("ok   both replicas drained and exited 0 on SIGTERM")
    results.append(("two replicas behind nginx", True, f"calls per replica {served}"))


def run(args, work):
    image = Image(args.image)
    deployment = ImageDeployment(args, work)
    results = []
    image.mount()
    try:
        check_facts(image, args.source_dir, results)
        check_assets(deployment, image, args.source_dir, results)
        first = check_one_replica(deployment, image, results)
        check_behind_nginx(deployment, image, first, results)
    except (Failure, lb.Failure, lb.Stopped, subprocess.TimeoutExpired, OSError) as error:
        deployment.dump_logs()
        results.append(("run", False, str(error)))
        print(f"FAIL {error}", file=sys.stderr)
    finally:
        deployment.stop_all()
        image.unmount()
    return results


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--image", required=True, help="image reference (build-image.sh)")
    parser.add_argument("--source-dir", required=True, help="the repository root")
    parser.add_argument("--nginx", help="nginx binary (default: from PATH or /usr/sbin)")
    args = parser.parse_args()
    args.source_dir = os.path.abspath(args.source_dir)
    if os.geteuid() != 0:
        print("FAILED: needs root (podman image mount, unshare, chroot)", file=sys.stderr)
        return 1
    try:
        args.nginx = lb.find_binary("nginx", args.nginx)
    except lb.Failure as error:
        print(f"FAILED: {error}", file=sys.stderr)
        return 1
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, lb.on_signal)
    work = tempfile.mkdtemp(prefix="hivt-image-")
    started = time.monotonic()
    results = run(args, work)
    failed = [r for r in results if not r[1]]
    passed = len(results) - len(failed)
    if failed:
        print(f"FAILED: {[f'{n}: {d}' for n, _, d in failed]}\n(logs kept in {work})",
              file=sys.stderr)
    else:
        import shutil
        shutil.rmtree(work, ignore_errors=True)
    print(f"image_test: {time.monotonic() - started:.1f} s")
    print(f"image_test: {passed} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
