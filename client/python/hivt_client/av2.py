"""Argoverse 2 scenario CSVs (data/scenes/*/scenario.csv) as Predict scenes and session frames.

The columns and rules are those of the C++ reader (src/scene/scenario_csv.cc): one row per track
and 10 Hz time step, steps 0-49 the history and 50-109 the ground truth; object_category 3 is
the focal agent, 2 a scored one, and the track "AV" the ego vehicle.
"""

import csv
import dataclasses
import glob
import os

from hivt.v1 import scene_pb2, session_pb2

HISTORY_STEPS = 50
STEP_NS = 100_000_000  # 10 Hz

_CITIES = {
    "austin": scene_pb2.CITY_AUSTIN, "ATX": scene_pb2.CITY_AUSTIN,
    "dearborn": scene_pb2.CITY_DEARBORN, "DTW": scene_pb2.CITY_DEARBORN,
    "miami": scene_pb2.CITY_MIAMI, "MIA": scene_pb2.CITY_MIAMI,
    "palo-alto": scene_pb2.CITY_PALO_ALTO, "PAO": scene_pb2.CITY_PALO_ALTO,
    "pittsburgh": scene_pb2.CITY_PITTSBURGH, "PIT": scene_pb2.CITY_PITTSBURGH,
    "washington-dc": scene_pb2.CITY_WASHINGTON_DC, "WDC": scene_pb2.CITY_WASHINGTON_DC,
}


@dataclasses.dataclass
class Observation:
    x: float
    y: float
    heading_rad: float = None
    velocity_x_mps: float = None
    velocity_y_mps: float = None


@dataclasses.dataclass
class Track:
    track_id: str
    object_type: int  # scene_pb2.ObjectType
    role: int  # scene_pb2.AgentRole
    observations: dict  # time step -> Observation


@dataclasses.dataclass
class Scenario:
    scenario_id: str
    city: int  # scene_pb2.City
    focal_track_id: str
    start_timestamp_ns: int
    num_steps: int
    tracks: list  # in the order of their first row

    def timestamp_ns(self, step):
        return self.start_timestamp_ns + step * STEP_NS

    def scene(self, map_json=None, now_step=HISTORY_STEPS - 1, **scene_fields):
        """The Predict scene of the history ending at `now_step`, with the HD map bytes inline
        when given; scene_fields are further Scene fields (num_modes=3, ...)."""
        scene = scene_pb2.Scene(scene_id=self.scenario_id, city=self.city,
                                frame=scene_pb2.COORDINATE_FRAME_AV2_CITY, **scene_fields)
        if map_json is not None:
            scene.hd_map.av2_map_json = map_json
        steps = range(max(0, now_step - HISTORY_STEPS + 1), now_step + 1)
        for track in self.tracks:
            if not any(step in track.observations for step in steps):
                continue
            agent = scene.agents.add(track_id=track.track_id, object_type=track.object_type,
                                     role=track.role)
            for step in steps:
                observation = track.observations.get(step)
                state = agent.states.add(valid=observation is not None)
                if observation is not None:
                    _copy_observation(observation, state)
        return scene

    def session_scene(self, map_json=None, **scene_fields):
        """The scene a SessionOpen carries: this scenario's without agents."""
        scene = self.scene(map_json, **scene_fields)
        del scene.agents[:]
        return scene

    def frame_objects(self, step):
        """The tracked objects observed at `step`, as a session frame carries them."""
        objects = []
        for track in self.tracks:
            observation = track.observations.get(step)
            if observation is None:
                continue
            tracked = session_pb2.TrackedObject(track_id=track.track_id,
                                                object_type=track.object_type, role=track.role)
            _copy_observation(observation, tracked)
            objects.append(tracked)
        return objects


def read_scenario(path):
    """The scenario of an AV2 scenario.csv."""
    tracks = {}
    first = None
    num_steps = 0
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            first = first or row
            step = int(row["timestep"])
            num_steps = max(num_steps, step + 1)
            track = tracks.get(row["track_id"])
            if track is None:
                track = Track(row["track_id"], _object_type(row["object_type"]),
                              _role(row["track_id"], int(row["object_category"])), {})
                tracks[track.track_id] = track
            track.observations[step] = Observation(
                float(row["position_x"]), float(row["position_y"]), _optional(row["heading"]),
                _optional(row["velocity_x"]), _optional(row["velocity_y"]))
    if first is None:
        raise ValueError(f"{path}: no rows")
    city = _CITIES.get(first["city"])
    if city is None:
        raise ValueError(f"{path}: unknown city '{first['city']}'")
    return Scenario(first["scenario_id"], city, first["focal_track_id"],
                    int(first["start_timestamp"]), num_steps, list(tracks.values()))


def map_beside(scenario_csv):
    """The path of the one log_map_archive_*.json beside a scenario.csv."""
    found = glob.glob(os.path.join(os.path.dirname(scenario_csv), "log_map_archive_*.json"))
    if len(found) != 1:
        raise ValueError(f"{len(found)} log_map_archive_*.json beside {scenario_csv}; name one")
    return found[0]


def _object_type(name):
    return scene_pb2.ObjectType.Value("OBJECT_TYPE_" + name.upper())


def _role(track_id, category):
    if category == 3:
        return scene_pb2.AGENT_ROLE_FOCAL
    if category == 2:
        return scene_pb2.AGENT_ROLE_SCORED
    if track_id == "AV":
        return scene_pb2.AGENT_ROLE_AV
    return scene_pb2.AGENT_ROLE_OTHER


def _optional(text):
    return float(text) if text else None


def _copy_observation(observation, message):
    message.x = observation.x
    message.y = observation.y
    for field in ("heading_rad", "velocity_x_mps", "velocity_y_mps"):
        value = getattr(observation, field)
        if value is not None:
            setattr(message, field, value)
