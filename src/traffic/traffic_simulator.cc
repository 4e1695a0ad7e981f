#include "traffic/traffic_simulator.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>
#include <random>
#include <utility>

#include <absl/strings/str_cat.h>

namespace hivt::traffic {
namespace {

constexpr double kStepS = 0.1;
constexpr double kInfinity = std::numeric_limits<double>::infinity();
constexpr double kLateralAccelMps2 = 2.5;  // comfortable in curves
constexpr double kLookAheadM = 120.0;      // route and leader search
constexpr int kDraws = 20;                 // scenes drawn before giving up on a focal agent

class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}
  double Uniform(double low, double high) {
    return std::uniform_real_distribution<double>(low, high)(engine_);
  }
  int Int(int low, int high) { return std::uniform_int_distribution<int>(low, high)(engine_); }
  bool Chance(double p) { return Uniform(0.0, 1.0) < p; }
  double Normal() { return std::normal_distribution<double>(0.0, 1.0)(engine_); }
  template <typename T>
  const T& Pick(const std::vector<T>& values) {
    return values[static_cast<size_t>(Int(0, static_cast<int>(values.size()) - 1))];
  }

 private:
  std::mt19937_64 engine_;
};

double Distance(const map::Point2& a, const map::Point2& b) {
  return std::hypot(b.x_m - a.x_m, b.y_m - a.y_m);
}

double SmoothStep(double t) {
  t = std::clamp(t, 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

struct Signal {
  double red_s = 0.0;
  double green_s = 0.0;
  double offset_s = 0.0;
  bool RedAt(double time_s) const {
    const double cycle = red_s + green_s;
    double phase = std::fmod(time_s + offset_s, cycle);
    if (phase < 0.0) phase += cycle;
    return phase < red_s;
  }
};

// A vehicle or cyclist on the lanes.
struct Driver {
  bool cyclist = false;
  int lane = 0;
  double arc_m = 0.0;
  double speed_mps = 0.0;
  double desired_speed_mps = 0.0;
  double max_accel_mps2 = 1.5;
  double comfortable_decel_mps2 = 2.0;
  double headway_s = 1.5;
  double min_gap_m = 2.0;
  double length_m = 4.5;
  std::vector<int> route;  // the lanes after `lane`, chosen as they come into view
  // One lane change: when it is due, and once begun its start and the offset it decays from.
  double change_due_s = kInfinity;
  double change_start_s = kInfinity;
  double change_duration_s = 4.0;
  double change_from_left_m = 0.0;
};

struct Walker {
  int lane = 0;
  double arc_m = 0.0;
  double left_m = 0.0;
  double speed_mps = 0.0;
  double direction = 1.0;  // along the lane (+1) or against it (-1)
  double pause_start_s = kInfinity;
  double pause_end_s = kInfinity;
  double cross_start_s = kInfinity;  // from then on it walks across the road to cross_to_left_m
  double cross_to_left_m = 0.0;
};

struct Standing {
  map::Point2 position_city_m;
  double heading_rad = 0.0;
};

struct Agent {
  scene::ObjectType type = scene::ObjectType::kVehicle;
  std::optional<Driver> driver;
  std::optional<Walker> walker;
  std::optional<Standing> standing;
  int first_visible_step = 0;  // partial tracks are seen only between these steps
  int last_visible_step = kScenarioSteps - 1;
  std::vector<map::Point2> positions;  // true, per recorded step
  std::vector<double> headings;
  std::vector<std::array<double, 2>> velocities;
};

class Simulation {
 public:
  Simulation(const RoadGraph& graph, const TrafficOptions& options, uint64_t seed)
      : graph_(graph), options_(options), random_(seed) {}

  // Places the agents; false when the graph gives no place for the ego vehicle.
  bool Populate(const std::vector<int>& vehicle_lanes);
  void Run();
  // Picks the focal and scored agents; false when no agent qualifies as focal.
  bool Label(SimulatedScene& scene);

 private:
  const RoadLane& LaneAt(int index) const { return graph_.lanes[static_cast<size_t>(index)]; }
  bool Usable(const Driver& driver, int lane) const {
    return driver.cyclist || LaneAt(lane).use != LaneUse::kBike;
  }
  double RestingLeft(const Driver& driver) const {
    return driver.cyclist ? -(0.5 * LaneAt(driver.lane).width_m - 0.8) : 0.0;
  }
  double LeftOffset(const Driver& driver, double time_s) const {
    const double progress = (time_s - driver.change_start_s) / driver.change_duration_s;
    return RestingLeft(driver) + driver.change_from_left_m * (1.0 - SmoothStep(progress));
  }
  void ExtendRoute(Driver& driver);
  double PathDistanceTo(const Driver& driver, int lane, double arc_m) const;
  double Acceleration(const Agent& self, double time_s) const;
  void MaybeChangeLane(Driver& driver, double time_s);
  void Step(double time_s);
  void Record(double time_s);
  void DeriveMotion();
  std::optional<Driver> NewDriver(const std::vector<int>& lanes, bool cyclist);
  std::vector<int> LanesNear(const map::Point2& point, double radius_m) const;
  void DrawSignals();

  const RoadGraph& graph_;
  const TrafficOptions& options_;
  Random random_;
  std::vector<std::optional<Signal>> signals_;  // per lane; set for some lanes with a stop line
  std::vector<Agent> agents_;                   // the ego vehicle first
  map::Point2 ego_start_;
};

std::vector<int> Simulation::LanesNear(const map::Point2& point, double radius_m) const {
  std::vector<int> near;
  for (size_t k = 0; k < graph_.lanes.size(); ++k) {
    const RoadLane& lane = graph_.lanes[k];
    const bool close =
        std::any_of(lane.points_city_m.begin(), lane.points_city_m.end(),
                    [&](const map::Point2& p) { return Distance(p, point) <= radius_m; });
    if (close) near.push_back(static_cast<int>(k));
  }
  return near;
}

std::optional<Driver> Simulation::NewDriver(const std::vector<int>& lanes, bool cyclist) {
  for (int attempt = 0; attempt < 30; ++attempt) {
    Driver driver;
    driver.cyclist = cyclist;
    driver.lane = random_.Pick(lanes);
    if (!Usable(driver, driver.lane)) continue;
    driver.arc_m = random_.Uniform(0.0, LaneAt(driver.lane).length_m());
    const map::Point2 at =
        PoseAlong(LaneAt(driver.lane), driver.arc_m, RestingLeft(driver)).position_city_m;
    const bool crowded = std::any_of(agents_.begin(), agents_.end(), [&](const Agent& other) {
      if (!other.driver) return false;
      const Driver& d = *other.driver;
      const map::Point2 there = PoseAlong(LaneAt(d.lane), d.arc_m, RestingLeft(d)).position_city_m;
      return Distance(at, there) < (cyclist || d.cyclist ? 4.0 : 9.0);
    });
    if (crowded) continue;
    if (cyclist) {
      driver.desired_speed_mps = random_.Uniform(3.0, 7.0);
      driver.max_accel_mps2 = random_.Uniform(0.6, 1.2);
      driver.comfortable_decel_mps2 = 1.5;
      driver.headway_s = 1.2;
      driver.min_gap_m = 1.5;
      driver.length_m = 1.8;
    } else {
      driver.desired_speed_mps =
          random_.Chance(0.2) ? random_.Uniform(4.0, 8.0) : random_.Uniform(8.0, 16.0);
      driver.max_accel_mps2 = random_.Uniform(1.0, 2.5);
      driver.comfortable_decel_mps2 = random_.Uniform(1.5, 3.0);
      driver.headway_s = random_.Uniform(1.0, 2.0);
      driver.min_gap_m = random_.Uniform(1.5, 3.0);
      driver.length_m = random_.Uniform(4.0, 5.5);
      if (random_.Chance(options_.lane_change_share)) {
        driver.change_due_s = random_.Uniform(0.0, kScenarioSteps * kStepS);
      }
    }
    driver.speed_mps =
        random_.Chance(0.15) ? 0.0 : driver.desired_speed_mps * random_.Uniform(0.3, 1.0);
    ExtendRoute(driver);
    return driver;
  }
  return std::nullopt;
}

void Simulation::DrawSignals() {
  signals_.assign(graph_.lanes.size(), std::nullopt);
  for (size_t k = 0; k < graph_.lanes.size(); ++k) {
    if (!graph_.lanes[k].stop_line_arc_m || !random_.Chance(options_.signal_share)) continue;
    Signal signal;
    signal.red_s = random_.Uniform(options_.min_red_s, options_.max_red_s);
    signal.green_s = random_.Uniform(options_.min_green_s, options_.max_green_s);
    signal.offset_s = random_.Uniform(0.0, signal.red_s + signal.green_s);
    signals_[k] = signal;
  }
}

bool Simulation::Populate(const std::vector<int>& vehicle_lanes) {
  DrawSignals();
  Agent ego;
  std::optional<Driver> ego_driver = NewDriver(vehicle_lanes, false);
  if (!ego_driver) return false;
  ego_driver->change_due_s = kInfinity;
  ego.driver = ego_driver;
  ego_start_ = PoseAlong(LaneAt(ego_driver->lane), ego_driver->arc_m, 0.0).position_city_m;
  agents_.push_back(std::move(ego));

  const std::vector<int> near = LanesNear(ego_start_, options_.spawn_radius_m);
  std::vector<int> near_vehicle_lanes;
  for (int lane : near) {
    if (LaneAt(lane).use != LaneUse::kBike) near_vehicle_lanes.push_back(lane);
  }
  if (near_vehicle_lanes.empty()) return false;
  const auto add = [&](Agent agent) {
    if (random_.Chance(options_.partial_track_share)) {
      agent.first_visible_step = random_.Int(0, 60);
      agent.last_visible_step = random_.Int(agent.first_visible_step + 5, kScenarioSteps - 1);
    }
    agents_.push_back(std::move(agent));
  };
  const int vehicles = random_.Int(options_.min_vehicles, options_.max_vehicles);
  for (int k = 0; k < vehicles; ++k) {
    std::optional<Driver> driver = NewDriver(near_vehicle_lanes, false);
    if (!driver) continue;
    Agent agent;
    agent.driver = std::move(driver);
    add(std::move(agent));
  }
  const int cyclists = random_.Int(0, options_.max_cyclists);
  for (int k = 0; k < cyclists; ++k) {
    std::optional<Driver> driver = NewDriver(near, true);
    if (!driver) continue;
    Agent agent;
    agent.type = scene::ObjectType::kCyclist;
    agent.driver = std::move(driver);
    add(std::move(agent));
  }
  const int pedestrians = random_.Int(0, options_.max_pedestrians);
  for (int k = 0; k < pedestrians; ++k) {
    Walker walker;
    walker.lane = random_.Pick(near_vehicle_lanes);
    const RoadLane& lane = LaneAt(walker.lane);
    walker.arc_m = random_.Uniform(0.0, lane.length_m());
    walker.left_m = -(0.5 * lane.width_m + random_.Uniform(1.5, 3.5));
    walker.speed_mps = random_.Chance(0.2) ? 0.0 : random_.Uniform(0.9, 1.7);
    walker.direction = random_.Chance(0.5) ? 1.0 : -1.0;
    if (random_.Chance(0.3)) {
      walker.pause_start_s = random_.Uniform(0.0, 10.0);
      walker.pause_end_s = walker.pause_start_s + random_.Uniform(1.0, 6.0);
    }
    if (walker.speed_mps > 0.0 && random_.Chance(0.25)) {
      walker.cross_start_s = random_.Uniform(0.0, 8.0);
      walker.cross_to_left_m =
          0.5 * lane.width_m + random_.Uniform(lane.width_m, 3.0 * lane.width_m);
    }
    Agent agent;
    agent.type = scene::ObjectType::kPedestrian;
    agent.walker = walker;
    add(std::move(agent));
  }
  const int parked = random_.Int(0, options_.max_parked);
  for (int k = 0; k < parked; ++k) {
    const RoadLane& lane = LaneAt(random_.Pick(near_vehicle_lanes));
    const bool is_static = random_.Chance(0.25);
    const LanePose pose = PoseAlong(lane, random_.Uniform(0.0, lane.length_m()),
                                    -(0.5 * lane.width_m + (is_static ? 2.0 : 1.0)));
    Agent agent;
    agent.type = is_static ? scene::ObjectType::kStatic : scene::ObjectType::kVehicle;
    agent.standing = Standing{pose.position_city_m, pose.heading_rad};
    add(std::move(agent));
  }
  return true;
}

void Simulation::ExtendRoute(Driver& driver) {
  double ahead = LaneAt(driver.lane).length_m() - driver.arc_m;
  for (int lane : driver.route) ahead += LaneAt(lane).length_m();
  while (ahead < kLookAheadM) {
    const int last = driver.route.empty() ? driver.lane : driver.route.back();
    std::vector<int> next;
    for (int successor : LaneAt(last).successors) {
      if (Usable(driver, successor)) next.push_back(successor);
    }
    if (next.empty()) return;  // the map ends: the lane continues straight
    driver.route.push_back(random_.Pick(next));
    ahead += LaneAt(driver.route.back()).length_m();
  }
}

double Simulation::PathDistanceTo(const Driver& driver, int lane, double arc_m) const {
  if (lane == driver.lane) return arc_m >= driver.arc_m ? arc_m - driver.arc_m : kInfinity;
  double offset = LaneAt(driver.lane).length_m() - driver.arc_m;
  for (int next : driver.route) {
    if (next == lane) return offset + arc_m;
    offset += LaneAt(next).length_m();
    if (offset > kLookAheadM) break;
  }
  return kInfinity;
}

// The intelligent driver model against the nearest obstacle ahead: a vehicle on the route (cars
// pass cyclists), a pedestrian crossing the lane, or a stop line while its signal is red.
double Simulation::Acceleration(const Agent& self, double time_s) const {
  const Driver& me = *self.driver;
  double gap = kInfinity;
  double obstacle_speed = 0.0;
  for (const Agent& other : agents_) {
    if (&other == &self) continue;
    if (other.driver && (me.cyclist || !other.driver->cyclist)) {
      const double distance = PathDistanceTo(me, other.driver->lane, other.driver->arc_m);
      const double bumper_gap = distance - 0.5 * (me.length_m + other.driver->length_m);
      if (distance < kInfinity && bumper_gap < gap) {
        gap = bumper_gap;
        obstacle_speed = other.driver->speed_mps;
      }
    }
    if (other.walker &&
        std::abs(other.walker->left_m) < 0.5 * LaneAt(other.walker->lane).width_m + 1.0) {
      const double distance = PathDistanceTo(me, other.walker->lane, other.walker->arc_m);
      if (distance - 0.5 * me.length_m - 1.5 < gap) {
        gap = distance - 0.5 * me.length_m - 1.5;
        obstacle_speed = 0.0;
      }
    }
  }
  std::vector<int> path{me.lane};
  path.insert(path.end(), me.route.begin(), me.route.end());
  for (int lane : path) {
    const RoadLane& road = LaneAt(lane);
    if (!road.stop_line_arc_m || !signals_[static_cast<size_t>(lane)] ||
        !signals_[static_cast<size_t>(lane)]->RedAt(time_s)) {
      continue;
    }
    const double distance = PathDistanceTo(me, lane, *road.stop_line_arc_m) - 0.5 * me.length_m;
    if (distance == kInfinity || distance > kLookAheadM) break;
    // Too close to stop comfortably: it drives on through the amber.
    if (distance > 0.0 && me.speed_mps * me.speed_mps / (2.0 * distance) < 4.0 && distance < gap) {
      gap = distance;
      obstacle_speed = 0.0;
    }
    break;
  }

  // Desired speed: its own, below what the curvature of this lane and of the lanes ahead allow
  // (braking towards each at the comfortable deceleration).
  const auto curve_speed = [](const RoadLane& road) {
    return std::sqrt(kLateralAccelMps2 / std::max(road.max_curvature_per_m, 1e-4));
  };
  double desired = std::min(me.desired_speed_mps, curve_speed(LaneAt(me.lane)));
  double offset = LaneAt(me.lane).length_m() - me.arc_m;
  for (int lane : me.route) {
    if (offset > 60.0) break;
    const double limit = curve_speed(LaneAt(lane));
    desired =
        std::min(desired, std::sqrt(limit * limit + 2.0 * me.comfortable_decel_mps2 * offset));
    offset += LaneAt(lane).length_m();
  }
  desired = std::max(desired, 1.0);

  const double v = me.speed_mps;
  double accel = me.max_accel_mps2 * (1.0 - std::pow(v / desired, 4.0));
  if (gap < kInfinity) {
    const double wanted_gap =
        me.min_gap_m +
        std::max(0.0, v * me.headway_s +
                          v * (v - obstacle_speed) /
                              (2.0 * std::sqrt(me.max_accel_mps2 * me.comfortable_decel_mps2)));
    const double ratio = wanted_gap / std::max(gap, 0.1);
    accel -= me.max_accel_mps2 * ratio * ratio;
  }
  return std::clamp(accel, -8.0, me.max_accel_mps2);
}

void Simulation::MaybeChangeLane(Driver& driver, double time_s) {
  if (time_s < driver.change_due_s) return;
  driver.change_due_s = kInfinity;
  const RoadLane& lane = LaneAt(driver.lane);
  std::vector<int> targets;
  for (int neighbor : {lane.left_neighbor, lane.right_neighbor}) {
    if (neighbor >= 0 && Usable(driver, neighbor)) targets.push_back(neighbor);
  }
  if (targets.empty() || lane.is_intersection || driver.arc_m > lane.length_m() - 10.0) return;
  const int target = random_.Pick(targets);
  const map::Point2 here =
      PoseAlong(lane, driver.arc_m, LeftOffset(driver, time_s)).position_city_m;
  const LaneProjection onto = ProjectOnto(LaneAt(target), here);
  if (onto.distance_m > 6.0) return;
  driver.lane = target;
  driver.arc_m = onto.arc_m;
  driver.route.clear();
  driver.change_start_s = time_s;
  driver.change_duration_s = random_.Uniform(3.0, 5.0);
  driver.change_from_left_m = onto.left_m;
  ExtendRoute(driver);
}

void Simulation::Step(double time_s) {
  std::vector<double> accelerations(agents_.size(), 0.0);
  for (size_t k = 0; k < agents_.size(); ++k) {
    if (agents_[k].driver) accelerations[k] = Acceleration(agents_[k], time_s);
  }
  for (size_t k = 0; k < agents_.size(); ++k) {
    Agent& agent = agents_[k];
    if (agent.driver) {
      Driver& driver = *agent.driver;
      const double speed = std::max(0.0, driver.speed_mps + accelerations[k] * kStepS);
      driver.arc_m += 0.5 * (driver.speed_mps + speed) * kStepS;
      driver.speed_mps = speed;
      while (driver.arc_m > LaneAt(driver.lane).length_m() && !driver.route.empty()) {
        driver.arc_m -= LaneAt(driver.lane).length_m();
        driver.lane = driver.route.front();
        driver.route.erase(driver.route.begin());
      }
      ExtendRoute(driver);
      MaybeChangeLane(driver, time_s);
    }
    if (agent.walker) {
      Walker& walker = *agent.walker;
      const bool paused = time_s >= walker.pause_start_s && time_s < walker.pause_end_s;
      if (paused || walker.speed_mps == 0.0) continue;
      if (time_s >= walker.cross_start_s && walker.left_m < walker.cross_to_left_m) {
        walker.left_m = std::min(walker.cross_to_left_m, walker.left_m + walker.speed_mps * kStepS);
      } else {
        walker.arc_m += walker.direction * walker.speed_mps * kStepS;
      }
    }
  }
}

void Simulation::Record(double time_s) {
  for (Agent& agent : agents_) {
    map::Point2 position;
    double heading = 0.0;
    if (agent.driver) {
      const Driver& driver = *agent.driver;
      const LanePose pose =
          PoseAlong(LaneAt(driver.lane), driver.arc_m, LeftOffset(driver, time_s));
      position = pose.position_city_m;
      heading = pose.heading_rad;
    } else if (agent.walker) {
      const Walker& walker = *agent.walker;
      position = PoseAlong(LaneAt(walker.lane), walker.arc_m, walker.left_m).position_city_m;
      heading = std::nan("");  // from its motion, once the run is done
    } else {
      position = agent.standing->position_city_m;
      heading = agent.standing->heading_rad;
    }
    agent.positions.push_back(position);
    agent.headings.push_back(heading);
  }
}

// Velocities by central differences of the true positions (one-sided at the ends), as a tracker
// estimates them; walkers face where they go and keep their heading while standing.
void Simulation::DeriveMotion() {
  for (Agent& agent : agents_) {
    const std::vector<map::Point2>& p = agent.positions;
    const size_t last = p.size() - 1;
    agent.velocities.resize(p.size());
    for (size_t s = 0; s <= last; ++s) {
      const size_t from = s == 0 ? 0 : s - 1;
      const size_t to = s == last ? last : s + 1;
      const double seconds = static_cast<double>(to - from) * kStepS;
      agent.velocities[s] = {(p[to].x_m - p[from].x_m) / seconds,
                             (p[to].y_m - p[from].y_m) / seconds};
    }
    if (!agent.walker) continue;
    double heading = PoseAlong(LaneAt(agent.walker->lane), agent.walker->arc_m, 0.0).heading_rad;
    for (size_t s = 0; s <= last; ++s) {
      const auto& v = agent.velocities[s];
      if (std::hypot(v[0], v[1]) > 0.2) {
        heading = std::atan2(v[1], v[0]);
        break;
      }
    }
    for (size_t s = 0; s <= last; ++s) {
      const auto& v = agent.velocities[s];
      if (std::hypot(v[0], v[1]) > 0.2) heading = std::atan2(v[1], v[0]);
      agent.headings[s] = heading;
    }
  }
}

void Simulation::Run() {
  const int warm_up_steps = static_cast<int>(std::lround(options_.warm_up_s / kStepS));
  for (int step = -warm_up_steps; step < kScenarioSteps; ++step) {
    const double time_s = step * kStepS;
    if (step >= 0) Record(time_s);
    Step(time_s);
  }
  DeriveMotion();
}

bool Simulation::Label(SimulatedScene& scene) {
  const std::vector<map::Point2>& ego = agents_.front().positions;
  std::vector<std::vector<bool>> visible(agents_.size());
  for (size_t k = 0; k < agents_.size(); ++k) {
    const Agent& agent = agents_[k];
    for (int step = 0; step < kScenarioSteps; ++step) {
      const size_t s = static_cast<size_t>(step);
      visible[k].push_back(k == 0 ||
                           (step >= agent.first_visible_step && step <= agent.last_visible_step &&
                            Distance(agent.positions[s], ego[s]) <= options_.sensor_range_m));
    }
  }
  const auto seen_throughout = [&](size_t k) {
    return std::all_of(visible[k].begin(), visible[k].end(), [](bool v) { return v; });
  };
  std::vector<size_t> focal_candidates;
  for (size_t k = 1; k < agents_.size(); ++k) {
    const Agent& agent = agents_[k];
    const bool moving =
        agent.driver && Distance(agent.positions.front(), agent.positions.back()) > 10.0;
    if (agent.type == scene::ObjectType::kVehicle && moving && seen_throughout(k)) {
      focal_candidates.push_back(k);
    }
  }
  if (focal_candidates.empty()) return false;
  const size_t focal = random_.Pick(focal_candidates);
  const size_t now = scene::kHistorySteps - 1;

  // Slowly varying position error, the same kind of wobble a tracker leaves.
  const double keep = 0.9;
  const double innovation = options_.position_noise_m * std::sqrt(1.0 - keep * keep);
  int scored = 0;
  for (size_t k = 0; k < agents_.size(); ++k) {
    const Agent& agent = agents_[k];
    SimulatedTrack track;
    track.track_id = k == 0 ? "AV" : std::to_string(10000 + k);
    track.object_type = agent.type;
    const int seen = static_cast<int>(std::count(visible[k].begin(), visible[k].end(), true));
    if (seen == 0) continue;  // never within range: not in the file
    track.object_category = seen < 20 ? 0 : 1;
    if (k == focal) {
      track.object_category = 3;
      scene.focal_track_id = track.track_id;
    } else if (k > 0 && scored < 5 && seen_throughout(k) &&
               agent.type != scene::ObjectType::kStatic &&
               Distance(agent.positions[now], ego[now]) <= 30.0) {
      track.object_category = 2;
      ++scored;
    }
    double noise_x = options_.position_noise_m * random_.Normal();
    double noise_y = options_.position_noise_m * random_.Normal();
    track.states.resize(kScenarioSteps);
    for (size_t s = 0; s < static_cast<size_t>(kScenarioSteps); ++s) {
      noise_x = keep * noise_x + innovation * random_.Normal();
      noise_y = keep * noise_y + innovation * random_.Normal();
      if (!visible[k][s]) continue;
      scene::AgentState& state = track.states[s];
      state.valid = true;
      state.x_m = agent.positions[s].x_m + (agent.standing ? 0.0 : noise_x);
      state.y_m = agent.positions[s].y_m + (agent.standing ? 0.0 : noise_y);
      state.heading_rad = std::remainder(agent.headings[s], 2.0 * M_PI);
      state.velocity_x_mps = agent.velocities[s][0];
      state.velocity_y_mps = agent.velocities[s][1];
    }
    scene.tracks.push_back(std::move(track));
  }
  return true;
}

}  // namespace

absl::Status TrafficOptions::Validate() const {
  const auto fail = [](const std::string& what) {
    return absl::InvalidArgumentError(absl::StrCat("traffic options: ", what));
  };
  if (min_vehicles < 0 || max_vehicles < min_vehicles) {
    return fail("need 0 <= min_vehicles <= max_vehicles");
  }
  if (max_cyclists < 0 || max_pedestrians < 0 || max_parked < 0) {
    return fail("agent counts must not be negative");
  }
  if (!(spawn_radius_m > 0.0) || !(sensor_range_m > 0.0)) {
    return fail("spawn_radius_m and sensor_range_m must be positive");
  }
  for (double share : {partial_track_share, signal_share, lane_change_share}) {
    if (!(share >= 0.0 && share <= 1.0)) return fail("shares must lie in [0, 1]");
  }
  if (!(min_red_s >= 0.0 && max_red_s >= min_red_s && min_green_s >= 0.0 &&
        max_green_s >= min_green_s && max_red_s + max_green_s > 0.0 &&
        min_red_s + min_green_s > 0.0)) {
    return fail("signal phases need 0 <= min <= max and a cycle longer than 0");
  }
  if (!(position_noise_m >= 0.0) || !(warm_up_s >= 0.0)) {
    return fail("position_noise_m and warm_up_s must not be negative");
  }
  return absl::OkStatus();
}

absl::StatusOr<SimulatedScene> SimulateTraffic(const RoadGraph& graph, const std::string& city,
                                               const TrafficOptions& options, uint64_t seed,
                                               const std::string& scenario_id) {
  if (absl::Status valid = options.Validate(); !valid.ok()) return valid;
  std::vector<int> vehicle_lanes;
  for (size_t k = 0; k < graph.lanes.size(); ++k) {
    if (graph.lanes[k].use != LaneUse::kBike) vehicle_lanes.push_back(static_cast<int>(k));
  }
  if (vehicle_lanes.empty()) {
    return absl::FailedPreconditionError("traffic: the road graph has no vehicle lane");
  }
  for (int draw = 0; draw < kDraws; ++draw) {
    Simulation simulation(graph, options, seed * kDraws + static_cast<uint64_t>(draw));
    if (!simulation.Populate(vehicle_lanes)) continue;
    simulation.Run();
    SimulatedScene scene;
    scene.scenario_id = scenario_id;
    scene.city = city;
    if (simulation.Label(scene)) return scene;
  }
  return absl::FailedPreconditionError(
      absl::StrCat("traffic: no draw of ", kDraws,
                   " gave a moving vehicle observed throughout (seed ", seed, ")"));
}

std::string ScenarioCsv(const SimulatedScene& scene) {
  std::string csv =
      "observed,track_id,object_type,object_category,timestep,position_x,position_y,heading,"
      "velocity_x,velocity_y,scenario_id,focal_track_id,city,start_timestamp,end_timestamp,"
      "num_timestamps\n";
  const std::string& city = scene.city;
  constexpr long long kLastTimestampNs = (kScenarioSteps - 1) * 100'000'000LL;
  char row[512];
  for (const SimulatedTrack& track : scene.tracks) {
    const std::string type(scene::ObjectTypeName(track.object_type));
    for (size_t step = 0; step < track.states.size(); ++step) {
      const scene::AgentState& state = track.states[step];
      if (!state.valid) continue;
      std::snprintf(row, sizeof(row),
                    "%s,%s,%s,%d,%zu,%.3f,%.3f,%.4f,%.3f,%.3f,%s,%s,%s,0,%lld,%d\n",
                    step < static_cast<size_t>(scene::kHistorySteps) ? "True" : "False",
                    track.track_id.c_str(), type.c_str(), track.object_category, step, state.x_m,
                    state.y_m, state.heading_rad.value_or(0.0), state.velocity_x_mps.value_or(0.0),
                    state.velocity_y_mps.value_or(0.0), scene.scenario_id.c_str(),
                    scene.focal_track_id.c_str(), city.c_str(), kLastTimestampNs, kScenarioSteps);
      csv += row;
    }
  }
  return csv;
}

}  // namespace hivt::traffic
