// hivt-synth-traffic: draws synthetic scenes on the lane graph of a real map (an AV2 log map
// archive, or an OSM extract in an AV2 city's frame or a named region's own frame) and writes each
// as a scene directory: scenario.csv
// and, for HD maps, a link to the map archive. Exit 0 when every scene was written, 1 on failure,
// 2 on usage errors.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <optional>
#include <string>
#include <system_error>
#include <utility>

#include <CLI/CLI.hpp>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>

#include "common/atomic_file.h"
#include "geo/city_frame.h"
#include "geo/utm_frame.h"
#include "map/hd_map_loader.h"
#include "map/hd_map_store.h"
#include "map/osm_region.h"
#include "map/region_area.h"
#include "map/region_cache.h"
#include "scene/scene_dir.h"
#include "traffic/road_graph.h"
#include "traffic/traffic_simulator.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

struct Flags {
  std::filesystem::path hd_map;
  std::filesystem::path osm;
  std::string city;
  // A region outside the AV2 cities: its name (the scenario's city column) and frame.
  std::string region;
  int utm_zone = 0;
  double origin_lat = std::nan("");
  double origin_lon = std::nan("");
  std::filesystem::path out_dir;
  std::string prefix = "synthetic";
  int scenes = 100;
  uint64_t seed = 1;
  hivt::traffic::TrafficOptions traffic;
};

// The city code AV2 puts in a log map archive's name ("..._MIA_city_47894.json").
std::optional<hivt::scene::City> CityOfMapFile(const std::filesystem::path& file) {
  const std::string name = file.filename().string();
  const size_t mark = name.find("_city_");
  if (mark == std::string::npos || mark < 3) return std::nullopt;
  return hivt::scene::CityFromCodeOrName(name.substr(mark - 3, 3));
}

// The lanes as the server reads the same map (its map store's and region cache's options), in
// `frame`.
absl::StatusOr<hivt::traffic::RoadGraph> LoadGraph(const Flags& flags,
                                                   const hivt::geo::CityFrameParams& frame) {
  if (!flags.hd_map.empty()) {
    absl::StatusOr<hivt::map::HdMap> map =
        hivt::map::LoadHdMapFile(flags.hd_map, hivt::map::HdMapStoreOptions().map);
    if (!map.ok()) return map.status();
    return hivt::traffic::RoadGraphFromHdMap(*map);
  }
  absl::StatusOr<std::unique_ptr<hivt::geo::CityFrame>> city_frame =
      hivt::geo::CityFrame::Create(frame);
  if (!city_frame.ok()) return city_frame.status();
  absl::StatusOr<hivt::map::OsmLanes> lanes = hivt::map::LoadOsmLanes(
      flags.osm, **city_frame, hivt::map::RegionCacheOptions().region.lanes);
  if (!lanes.ok()) return lanes.status();
  return hivt::traffic::RoadGraphFromOsm(*lanes);
}

// The scenario's city column and the frame its positions are in: an AV2 city's, or the region's.
absl::StatusOr<std::pair<std::string, hivt::geo::CityFrameParams>> SceneFrame(const Flags& flags) {
  if (!flags.region.empty()) {
    if (absl::Status name = hivt::map::ValidateRegionName(flags.region, "--region"); !name.ok()) {
      return name;
    }
    absl::StatusOr<hivt::geo::CityFrameParams> frame = hivt::geo::UtmFrameAt(
        hivt::geo::LonLat{flags.origin_lon, flags.origin_lat}, flags.utm_zone, flags.region);
    if (!frame.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("--origin-lat/--origin-lon/--utm-zone: ", frame.status().message()));
    }
    return std::make_pair(flags.region, *std::move(frame));
  }
  std::optional<hivt::scene::City> city = flags.city.empty()
                                              ? CityOfMapFile(flags.hd_map)
                                              : hivt::scene::CityFromCodeOrName(flags.city);
  if (!city) {
    return absl::InvalidArgumentError("--city: unknown or missing city (AV2 code or name)");
  }
  absl::StatusOr<hivt::geo::CityFrameParams> frame =
      hivt::geo::FindAv2CityFrame(hivt::scene::CityCode(*city));
  if (!frame.ok()) return frame.status();
  return std::make_pair(std::string(hivt::scene::CityName(*city)), *std::move(frame));
}

int Run(const Flags& flags) {
  absl::StatusOr<std::pair<std::string, hivt::geo::CityFrameParams>> frame = SceneFrame(flags);
  if (!frame.ok()) {
    std::cerr << "error: " << frame.status().message() << "\n";
    return kExitUsage;
  }
  const auto& [city_column, frame_params] = *frame;
  absl::StatusOr<hivt::traffic::RoadGraph> graph = LoadGraph(flags, frame_params);
  if (!graph.ok()) {
    std::cerr << "error: " << graph.status().message() << "\n";
    return kExitFailure;
  }
  std::error_code error;
  const std::filesystem::path map_target = flags.hd_map.empty()
                                               ? std::filesystem::path()
                                               : std::filesystem::canonical(flags.hd_map, error);
  if (error) {
    std::cerr << "error: " << flags.hd_map.string() << ": " << error.message() << "\n";
    return kExitFailure;
  }
  std::map<hivt::scene::ObjectType, long> agents_by_type;
  for (int k = 0; k < flags.scenes; ++k) {
    const std::string id = absl::StrFormat("%s_%06d", flags.prefix, k);
    absl::StatusOr<hivt::traffic::SimulatedScene> scene = hivt::traffic::SimulateTraffic(
        *graph, city_column, flags.traffic, flags.seed * 1000003 + static_cast<uint64_t>(k), id);
    if (!scene.ok()) {
      std::cerr << "error: scene " << id << ": " << scene.status().message() << "\n";
      return kExitFailure;
    }
    const std::filesystem::path dir = flags.out_dir / id;
    if (std::filesystem::create_directories(dir, error); error) {
      std::cerr << "error: " << dir.string() << ": " << error.message() << "\n";
      return kExitFailure;
    }
    if (absl::Status written = hivt::WriteFileAtomically(dir / hivt::scene::kScenarioFileName,
                                                         hivt::traffic::ScenarioCsv(*scene));
        !written.ok()) {
      std::cerr << "error: " << written.message() << "\n";
      return kExitFailure;
    }
    if (!map_target.empty()) {
      const std::filesystem::path link = dir / map_target.filename();
      std::filesystem::remove(link, error);
      std::filesystem::create_symlink(map_target, link, error);
      if (error) {
        std::cerr << "error: " << link.string() << ": " << error.message() << "\n";
        return kExitFailure;
      }
    }
    for (const hivt::traffic::SimulatedTrack& track : scene->tracks)
      ++agents_by_type[track.object_type];
    if ((k + 1) % 100 == 0 || k + 1 == flags.scenes) {
      std::fprintf(stderr, "\r%d/%d scenes", k + 1, flags.scenes);
    }
  }
  std::fprintf(stderr, "\n");
  std::printf("%d scenes in %s (%zu lanes); tracks per scene:", flags.scenes,
              flags.out_dir.string().c_str(), graph->lanes.size());
  for (const auto& [type, count] : agents_by_type) {
    std::printf(" %s %.1f", std::string(hivt::scene::ObjectTypeName(type)).c_str(),
                static_cast<double>(count) / flags.scenes);
  }
  std::printf("\n");
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  Flags flags;
  CLI::App app{"hivt-synth-traffic: synthetic AV2 scenes on the lane graph of a real map"};
  auto* hd = app.add_option("--hd-map", flags.hd_map, "AV2 log_map_archive_*.json")
                 ->check(CLI::ExistingFile);
  auto* osm = app.add_option("--osm", flags.osm,
                             "OSM extract (.osm, .osm.pbf) in --city's or --region's frame")
                  ->check(CLI::ExistingFile);
  hd->excludes(osm);
  auto* city = app.add_option("--city", flags.city,
                              "AV2 city code or name (default: from the HD map's name)");
  auto* region = app.add_option("--region", flags.region,
                                "a region outside the AV2 cities (with --osm): its name, written "
                                "as the scenes' city; needs --origin-lat and --origin-lon");
  region->excludes(city)->excludes(hd);
  app.add_option("--utm-zone", flags.utm_zone, "the region frame's UTM zone (0: the origin's)")
      ->needs(region);
  app.add_option("--origin-lat", flags.origin_lat, "the region frame's origin, degrees")
      ->needs(region);
  app.add_option("--origin-lon", flags.origin_lon, "the region frame's origin, degrees")
      ->needs(region);
  app.add_option("--out", flags.out_dir, "directory for the scene directories")->required();
  app.add_option("--prefix", flags.prefix, "scene name prefix");
  app.add_option("--scenes", flags.scenes, "scenes to draw")->check(CLI::PositiveNumber);
  app.add_option("--seed", flags.seed,
                 "seed of the first scene; scene k uses a seed derived from it");
  app.add_option("--min-vehicles", flags.traffic.min_vehicles, "vehicles per scene, at least");
  app.add_option("--max-vehicles", flags.traffic.max_vehicles, "vehicles per scene, at most");
  app.add_option("--max-pedestrians", flags.traffic.max_pedestrians,
                 "pedestrians per scene, at most");
  app.add_option("--max-cyclists", flags.traffic.max_cyclists, "cyclists per scene, at most");
  app.add_option("--signal-share", flags.traffic.signal_share, "share of stop lines with a signal");
  app.add_option("--lane-change-share", flags.traffic.lane_change_share,
                 "share of vehicles that change lanes once");
  CLI11_PARSE(app, argc, argv);
  if (flags.hd_map.empty() == flags.osm.empty()) {
    std::cerr << "error: give one of --hd-map and --osm\n";
    return kExitUsage;
  }
  if (absl::Status valid = flags.traffic.Validate(); !valid.ok()) {
    std::cerr << "error: " << valid.message() << "\n";
    return kExitUsage;
  }
  return Run(flags);
}
