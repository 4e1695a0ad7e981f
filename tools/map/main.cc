// hivt-map: tiled lane stores of OSM extracts, for regions too large to load whole, and AV2 log
// maps as Lanelet2 files.
//
//   hivt-map build --osm FILE --out DIR --utm-zone Z --origin-lat LAT --origin-lon LON
//                  [--name NAME] [--tile-size-m 2000]
//   hivt-map info --store DIR
//   hivt-map frame --osm FILE [--name NAME]
//   hivt-map lanelet2 --from-av2 FILE.json [--city CODE] --out FILE.osm
//
// build reads the extract, builds its lanes in the frame {zone Z, origin LAT/LON} with the
// server's options (RegionCacheOptions().region) and writes the store to DIR atomically. Exit 0
// on success, 1 on failure, 2 on usage errors. frame prints the maps.osm.regions entry of an
// extract with a frame to pin in the config: the UTM zone and, rounded to 0.001 degrees, the centre
// of the extract's area (its stated bounds, else the hull of its road nodes). lanelet2 writes an
// AV2 log map archive as a Lanelet2 file for parity tests and demos (tools/map/lanelet2_from_av2.h)
// in the frame of --city, an AV2 code or city name ("PIT", "pittsburgh"), by default the city in
// the archive's name (`..._<CITY>_city_<n>.json`, sensor logs), and prints what it wrote.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <absl/strings/str_format.h>

#include "common/atomic_file.h"
#include "geo/city_frame.h"
#include "geo/utm_frame.h"
#include "map/hd_map_loader.h"
#include "map/lanelet2_from_av2.h"
#include "map/osm_loader.h"
#include "map/osm_region.h"
#include "map/region_area.h"
#include "map/region_cache.h"
#include "map/tiled_lane_store.h"
#include "map/tiled_lane_store_builder.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

struct BuildFlags {
  std::filesystem::path osm;
  std::filesystem::path out_dir;
  std::string name;
  int utm_zone = 0;
  double origin_lat_deg = 0.0;
  double origin_lon_deg = 0.0;
  double tile_size_m = hivt::map::TiledLaneStoreBuildOptions().tile_size_m;
};

void PrintInfo(const hivt::map::TiledLaneStoreInfo& info) {
  absl::PrintF("store         %s\n", info.file.string());
  absl::PrintF("format        %d, store version %s, built %d (unix s)\n", info.format_version,
               info.store_version, info.built_unix_seconds);
  absl::PrintF("region        %s\n", info.name);
  absl::PrintF("frame         UTM %dN, origin %.7f, %.7f (E %.3f N %.3f)\n", info.frame.utm_zone,
               info.frame.origin_lat_deg, info.frame.origin_lon_deg, info.frame.origin_easting_m,
               info.frame.origin_northing_m);
  absl::PrintF("source        %s, %d bytes, sha256 %s\n", info.source_file, info.source_bytes,
               info.source_sha256);
  absl::PrintF(
      "lanes         %d kept nodes, %d polylines, %d segments (%d intersection), %d "
      "markers\n",
      info.num_kept_nodes, info.num_polylines, info.num_segments, info.num_intersection_segments,
      info.num_markers);
  absl::PrintF("bbox (m)      [%.1f, %.1f] x [%.1f, %.1f]\n", info.bbox_city.min_x_m,
               info.bbox_city.max_x_m, info.bbox_city.min_y_m, info.bbox_city.max_y_m);
  absl::PrintF("bbox (WGS84)  lon [%.7f, %.7f], lat [%.7f, %.7f]; polygon of %d points\n",
               info.area.box.min_lon_deg, info.area.box.max_lon_deg, info.area.box.min_lat_deg,
               info.area.box.max_lat_deg, info.area.polygon.size());
  absl::PrintF("tiles         %d of %.0f m, %d bytes in all\n", info.tiles_total, info.tile_size_m,
               info.file_bytes);
}

int Build(const BuildFlags& flags) {
  absl::StatusOr<hivt::geo::CityFrameParams> frame = hivt::geo::UtmFrameAt(
      hivt::geo::LonLat{flags.origin_lon_deg, flags.origin_lat_deg}, flags.utm_zone, flags.name);
  if (!frame.ok()) {
    std::cerr << "error: frame: " << frame.status().message() << "\n";
    return kExitUsage;
  }
  hivt::map::TiledLaneStoreBuildOptions options;
  options.name = flags.name.empty() ? flags.osm.stem().stem().string() : flags.name;
  options.tile_size_m = flags.tile_size_m;
  options.region = hivt::map::RegionCacheOptions().region;
  absl::StatusOr<hivt::map::TiledLaneStoreBuildReport> report =
      hivt::map::BuildTiledLaneStore(flags.osm, *frame, options, flags.out_dir);
  if (!report.ok()) {
    std::cerr << "error: " << report.status().message() << "\n";
    return kExitFailure;
  }
  PrintInfo(report->info);
  absl::PrintF("seconds       read %.3f, lanes %.3f, tiles %.3f, write %.3f\n",
               report->read_seconds, report->lanes_seconds, report->tiles_seconds,
               report->write_seconds);
  return kExitOk;
}

int Info(const std::filesystem::path& dir) {
  absl::StatusOr<hivt::map::TiledLaneStoreInfo> info = hivt::map::TiledLaneStore::ReadInfo(dir);
  if (!info.ok()) {
    std::cerr << "error: " << info.status().message() << "\n";
    return kExitFailure;
  }
  PrintInfo(*info);
  return kExitOk;
}

// The area of an extract as the server finds it (map::LoadOsmRegion): its stated bounds, else the
// convex hull of its road nodes.
absl::StatusOr<hivt::map::RegionArea> AreaOfExtract(const std::filesystem::path& file) {
  absl::StatusOr<std::optional<hivt::map::LonLatBox>> bounds = hivt::map::ReadOsmFileBounds(file);
  if (!bounds.ok()) return bounds.status();
  if (*bounds) return hivt::map::AreaOfBox(**bounds);
  absl::StatusOr<hivt::map::OsmRoadNetwork> network = hivt::map::ReadOsmRoadNetwork(file);
  if (!network.ok()) return network.status();
  std::vector<hivt::geo::LonLat> nodes;
  for (const hivt::map::OsmWayNode& node : network->way_nodes) {
    if (node.present()) nodes.push_back({node.lon_deg, node.lat_deg});
  }
  return hivt::map::ConvexHullArea(nodes);
}

int Frame(const std::filesystem::path& osm, const std::string& name_flag) {
  absl::StatusOr<hivt::map::RegionArea> area = AreaOfExtract(osm);
  if (!area.ok()) {
    std::cerr << "error: " << area.status().message() << "\n";
    return kExitFailure;
  }
  const hivt::map::LonLatBox& box = area->box;
  const double lat = std::round((box.min_lat_deg + box.max_lat_deg) / 2.0 * 1000.0) / 1000.0;
  const double lon = std::round((box.min_lon_deg + box.max_lon_deg) / 2.0 * 1000.0) / 1000.0;
  const int zone = hivt::geo::UtmZoneOfLongitude(lon);
  const std::string name = name_flag.empty() ? osm.stem().stem().string() : name_flag;
  if (absl::Status valid = hivt::map::ValidateRegionName(name, "--name"); !valid.ok()) {
    std::cerr << "error: " << valid.message() << "\n";
    return kExitUsage;
  }
  absl::PrintF("# maps.osm.regions entry for %s: lon %.6f to %.6f, lat %.6f to %.6f\n",
               osm.string(), box.min_lon_deg, box.max_lon_deg, box.min_lat_deg, box.max_lat_deg);
  absl::PrintF("%s:\n  file: \"%s\"\n  frame: {utm_zone: %d, origin_lat: %.3f, origin_lon: %.3f}\n",
               name, osm.string(), zone, lat, lon);
  const double central_lon = -183.0 + 6.0 * zone;
  const double widest_lat = std::min(std::abs(box.min_lat_deg), std::abs(box.max_lat_deg));
  const double reach_m =
      std::max(std::abs(box.min_lon_deg - central_lon), std::abs(box.max_lon_deg - central_lon)) *
      111'320.0 * std::cos(widest_lat * M_PI / 180.0);
  if (reach_m > hivt::map::kMaxDistanceFromCentralMeridianM) {
    absl::FPrintF(stderr,
                  "warning: the extract reaches about %.0f km from zone %d's central meridian; "
                  "the server refuses a region beyond %.0f km: split it\n",
                  reach_m / 1000.0, zone, hivt::map::kMaxDistanceFromCentralMeridianM / 1000.0);
  }
  return kExitOk;
}

struct Lanelet2Flags {
  std::filesystem::path av2_archive;
  std::string city;
  std::filesystem::path out;
};

int Lanelet2(const Lanelet2Flags& flags) {
  std::optional<std::string> city = hivt::map_tool::CityCodeOfArchiveName(flags.av2_archive);
  if (!flags.city.empty()) city = flags.city;
  if (!city) {
    std::cerr << "error: --city is required: " << flags.av2_archive.filename().string()
              << " does not name its city (..._<CITY>_city_<n>.json)\n";
    return kExitUsage;
  }
  absl::StatusOr<hivt::geo::CityFrameParams> frame = hivt::geo::FindAv2CityFrame(*city);
  if (!frame.ok()) {
    std::cerr << "error: --city: " << frame.status().message() << "\n";
    return kExitUsage;
  }
  absl::StatusOr<hivt::map::HdMap> map = hivt::map::LoadHdMapFile(flags.av2_archive);
  if (!map.ok()) {
    std::cerr << "error: " << map.status().message() << "\n";
    return kExitFailure;
  }
  absl::StatusOr<hivt::map_tool::Lanelet2Conversion> conversion =
      hivt::map_tool::ConvertAv2ToLanelet2(*map, *frame);
  if (!conversion.ok()) {
    std::cerr << "error: " << flags.av2_archive.string() << ": " << conversion.status().message()
              << "\n";
    return kExitFailure;
  }
  if (absl::Status written = hivt::WriteFileAtomically(flags.out, conversion->osm_xml);
      !written.ok()) {
    std::cerr << "error: " << written.message() << "\n";
    return kExitFailure;
  }
  absl::PrintF("%s: %d lanes, %d nodes, %d ways, %d intersection lanes, frame %s\n",
               flags.out.string(), conversion->num_lanes, conversion->num_nodes,
               conversion->num_ways, conversion->num_intersection_lanes, frame->code);
  return kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hivt-map: tiled lane stores of OSM extracts, AV2 log maps as Lanelet2"};
  app.require_subcommand(1);
  BuildFlags build;
  CLI::App* build_command = app.add_subcommand("build", "write the tiled lane store of an extract");
  build_command->add_option("--osm", build.osm, "the extract (.osm.pbf, .osm, ...)")
      ->required()
      ->check(CLI::ExistingFile);
  build_command->add_option("--out", build.out_dir, "the store's directory (replaced atomically)")
      ->required();
  build_command->add_option("--utm-zone", build.utm_zone, "UTM zone of the frame (north), 1-60")
      ->required()
      ->check(CLI::Range(1, 60));
  build_command->add_option("--origin-lat", build.origin_lat_deg, "frame origin, WGS84 degrees")
      ->required();
  build_command->add_option("--origin-lon", build.origin_lon_deg, "frame origin, WGS84 degrees")
      ->required();
  build_command->add_option("--name", build.name, "region name (default: the file's stem)");
  build_command->add_option("--tile-size-m", build.tile_size_m, "tile edge in metres")
      ->check(CLI::Range(100.0, 100000.0));
  std::filesystem::path store;
  CLI::App* info_command = app.add_subcommand("info", "print a store's header");
  info_command->add_option("--store", store, "the store's directory")->required();
  std::filesystem::path frame_osm;
  std::string frame_name;
  CLI::App* frame_command =
      app.add_subcommand("frame", "print a regions entry with a frame to pin for an extract");
  frame_command->add_option("--osm", frame_osm, "the extract (.osm.pbf, .osm, ...)")
      ->required()
      ->check(CLI::ExistingFile);
  frame_command->add_option("--name", frame_name, "region name (default: the file's stem)");
  Lanelet2Flags lanelet2;
  CLI::App* lanelet2_command =
      app.add_subcommand("lanelet2", "write an AV2 log map as a Lanelet2 file (parity, demos)");
  // Not CLI::ExistingFile: a missing archive is a failure (exit 1) naming it, as for any unreadable
  // map.
  lanelet2_command->add_option("--from-av2", lanelet2.av2_archive, "log_map_archive_*.json")
      ->required();
  lanelet2_command->add_option("--city", lanelet2.city,
                               "AV2 city code or name (default: from the archive's name)");
  lanelet2_command
      ->add_option("--out", lanelet2.out, "the Lanelet2 .osm file (replaced atomically)")
      ->required();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    const int code = app.exit(error);
    return code == 0 ? kExitOk : kExitUsage;
  }
  if (build_command->parsed()) return Build(build);
  if (frame_command->parsed()) return Frame(frame_osm, frame_name);
  if (lanelet2_command->parsed()) return Lanelet2(lanelet2);
  return Info(store);
}
