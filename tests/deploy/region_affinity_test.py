#!/usr/bin/env python3
"""Region affinity behind the load balancer (docs/deployment.md), all on loopback: two real
hivt-server replicas with the bundled config (HiVT; the OSM regions ATX, MIA and PIT of
data/osm) behind a real nginx running deploy/compose/nginx/nginx-region-affinity.conf, as
tests/deploy/loopback_deployment.py sets them up. Predict calls with a bundled scene of each
region and the request header x-hivt-region naming it, interleaved, all land on one replica per
region, which alone loads the region. Calls without the header are answered by both replicas in
turn. After the replica of PIT is killed (SIGKILL), every region's calls succeed on the other.
Each call is attributed to the replica whose hivt_requests_total{method="Predict"} counted it.
Answers to calls whose scenes are all in one region carry the trailer x-hivt-region naming it
(docs/api.md 3.3), and a call mixing regions none; that check comes last, after routing and
failover. Driven with the generated stubs; run by ctest with them and client/python on
PYTHONPATH."""

import collections
import glob
import os
import sys

import grpc

from hivt.v1 import prediction_service_pb2, prediction_service_pb2_grpc, scene_pb2
from hivt_client import av2
from hivt_client.client import open_channel

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from loopback_deployment import (  # noqa: E402
    START_TIMEOUT_S, Deployment, Failure, argument_parser, find_binary, kill, parse_args,
    run_test, start_nginx, start_replicas)

NGINX_CONFIG = "nginx-region-affinity.conf"
REGION_KEY = "x-hivt-region"  # the request header nginx hashes, and the answer's trailer
# The regions of the bundled scenes: their AV2 cities, named by their codes.
REGION_OF_CITY = {scene_pb2.CITY_AUSTIN: "ATX", scene_pb2.CITY_MIAMI: "MIA",
                  scene_pb2.CITY_PITTSBURGH: "PIT"}
VICTIM_REGION = "PIT"
ROUNDS = 3  # calls per region before the kill, the regions taking turns
ROUNDS_AFTER_KILL = 1
CALLS_WITHOUT_HEADER = 6
# HiVT on the ASan build: about 1.5 s for the largest bundled scene, more on a loaded machine.
CALL_TIMEOUT_S = 60.0


def region_scenes(source_dir):
    """A Predict scene per region, OSM-mapped, from the first bundled scenario in it."""
    scenes = {}
    for scenario_csv in sorted(glob.glob(os.path.join(source_dir, "data", "scenes", "*",
                                                      "scenario.csv"))):
        scenario = av2.read_scenario(scenario_csv)
        region = REGION_OF_CITY.get(scenario.city)
        if region and region not in scenes:
            scenes[region] = scenario.scene(map_source=scene_pb2.MAP_SOURCE_OSM)
    missing = set(REGION_OF_CITY.values()) - set(scenes)
    if missing:
        raise Failure(f"data/scenes has no scenario in {sorted(missing)}")
    return dict(sorted(scenes.items()))


def region_metric(replica, name, region, **labels):
    """A counter of the OSM region cache for an AV2 city's region, labelled by its code."""
    wanted = dict(labels, city=region)
    return replica.metric(name, lambda got: all(got.get(k) == v for k, v in wanted.items()))


class Caller:
    """Predict calls through nginx, each attributed to the replica that answered it."""

    def __init__(self, deployment, channel, replicas):
        self.deployment = deployment
        self.stub = prediction_service_pb2_grpc.PredictionServiceStub(channel)
        self.live = list(replicas)
        # Trailers that differ from docs/api.md 3.3: (what was sent, trailer got, trailer due).
        self.wrong_trailers = []

    def predict(self, scenes, header=None):
        """Sends `scenes` (region name -> scene) with `header` as x-hivt-region (none: left
        out); returns the live replica whose Predict counter counted the call."""
        before = [r.predict_calls() for r in self.live]
        sent = f"{sorted(scenes)} with {REGION_KEY}: {header or '(none)'}"
        metadata = [(REGION_KEY, header)] if header else []
        request = prediction_service_pb2.PredictRequest(scenes=list(scenes.values()))
        try:
            response, call = self.stub.Predict.with_call(request, metadata=metadata,
                                                         timeout=CALL_TIMEOUT_S)
        except grpc.RpcError as error:
            raise Failure(f"Predict of {sent}: {error.code().name} {error.details()}")
        for region, forecast in zip(scenes, response.scenes):
            if not forecast.map_version.startswith(f"osm:{region}@"):
                raise Failure(f"Predict of {sent}: the {region} scene was answered with map "
                              f"{forecast.map_version!r}, not its OSM region")
        trailer = dict(call.trailing_metadata() or ()).get(REGION_KEY)
        due = next(iter(scenes)) if len(scenes) == 1 else None
        if trailer != due:
            self.wrong_trailers.append((sent, trailer, due))

        # A replica counts a call once it is done, which may be just after the client has it.
        def counted():
            served = [r.predict_calls() - b for r, b in zip(self.live, before)]
            return sum(served) > 0 and served

        served = self.deployment.wait_for(f"a replica to count the Predict of {sent}", counted,
                                          START_TIMEOUT_S)
        if sorted(served) != [0] * (len(served) - 1) + [1]:
            raise Failure(f"Predict of {sent}: the replicas counted {served}; one call was sent")
        return self.live[served.index(1)]


def check_routed(caller, scenes, rounds, phase):
    """Each region's calls, the regions taking turns, all land on one replica; returns each
    region's replica."""
    owners = {}
    for number in range(rounds):
        for region, scene in scenes.items():
            replica = caller.predict({region: scene}, header=region)
            owner = owners.setdefault(region, replica)
            if replica is not owner:
                raise Failure(f"{phase}: {REGION_KEY}: {region} call {number + 1} landed on "
                              f"{replica.name}, the earlier ones on {owner.name}")
    print(f"{phase}: {rounds * len(scenes)} calls, each region's on one replica: "
          + ", ".join(f"{region} -> {owner.name}" for region, owner in owners.items()))
    return owners


def check_loaded_once(replicas, owners):
    """Only the replica a region's calls land on looked the region up and loaded it."""
    for region, owner in owners.items():
        for replica in replicas:
            lookups = region_metric(replica, "hivt_osm_region_lookups_total", region)
            loads = region_metric(replica, "hivt_osm_region_loads_total", region, result="ok")
            if replica is owner and loads < 1:
                raise Failure(f"{replica.name} answered the {region} calls but never loaded "
                              f"{region} (hivt_osm_region_loads_total {loads:.0f})")
            if replica is not owner and (lookups or loads):
                raise Failure(f"{replica.name} got no {region} call yet looked {region} up "
                              f"{lookups:.0f} times and loaded it {loads:.0f} times")
    print("each region loaded and looked up by its own replica only "
          "(hivt_osm_region_lookups_total, hivt_osm_region_loads_total)")


def check_without_header(caller, scenes, replicas):
    region = next(iter(scenes))
    served = collections.Counter(caller.predict({region: scenes[region]}).name
                                 for _ in range(CALLS_WITHOUT_HEADER))
    print(f"{CALLS_WITHOUT_HEADER} {region} calls without {REGION_KEY}: answered "
          + ", ".join(f"{r.name} {served[r.name]}" for r in replicas))
    if len(served) != len(replicas):
        raise Failure(f"calls without {REGION_KEY} all went to {served}; nginx should balance "
                      "them round robin over every replica")
    # Mixed regions, sent where both are loaded already: with regions to load, a replica
    # answers all but one scene UNAVAILABLE (maps.osm.max_waiters).
    mixed = {region: scenes[region], VICTIM_REGION: scenes[VICTIM_REGION]}
    caller.predict(mixed, header=VICTIM_REGION)
    print(f"a call with scenes in {sorted(mixed)}: OK")


def check_failover(caller, scenes, owners, replicas):
    victim = owners[VICTIM_REGION]
    survivor = next(r for r in replicas if r is not victim)
    moved = sorted(region for region, owner in owners.items() if owner is victim)
    kill(victim.process)
    caller.live = [survivor]
    # PIT first: its call is the one that finds the connection refused and moves on the ring.
    check_routed(caller, {VICTIM_REGION: scenes[VICTIM_REGION], **scenes}, ROUNDS_AFTER_KILL,
                 f"{victim.name} killed")
    for region in moved:
        if region_metric(survivor, "hivt_osm_region_loads_total", region, result="ok") < 1:
            raise Failure(f"{survivor.name} answered the {region} calls without loading {region}")
    print(f"{victim.name} killed: its regions {moved} moved to {survivor.name}, which loaded "
          "them; every call OK")


def check_trailers(caller):
    if caller.wrong_trailers:
        raise Failure(f"routing and failover passed, but {len(caller.wrong_trailers)} answers "
                      f"had the wrong {REGION_KEY} trailer (docs/api.md 3.3), e.g. "
                      + "; ".join(f"Predict of {sent}: got {got!r}, due {due!r}"
                                  for sent, got, due in caller.wrong_trailers[:3]))
    print(f"every answer's {REGION_KEY} trailer named its one region (none for mixed regions)")


def run(args, work):
    scenes = region_scenes(args.source_dir)
    with Deployment(args, work) as deployment:
        replicas = start_replicas(deployment, ["replica-a", "replica-b"])
        target = start_nginx(deployment, args.nginx, replicas, NGINX_CONFIG)
        print(f"replicas {[(r.listen, r.metrics) for r in replicas]}, nginx {target} "
              f"({NGINX_CONFIG})")
        with open_channel(target) as channel:
            caller = Caller(deployment, channel, replicas)
            owners = check_routed(caller, scenes, ROUNDS, "routing")
            check_loaded_once(replicas, owners)
            check_without_header(caller, scenes, replicas)
            check_failover(caller, scenes, owners, replicas)
            check_trailers(caller)


def main():
    args = parse_args(argument_parser(__doc__))

    def test(work):
        args.nginx = find_binary("nginx", args.nginx)
        run(args, work)

    return run_test("hivt-region-affinity-", test)


if __name__ == "__main__":
    sys.exit(main())
