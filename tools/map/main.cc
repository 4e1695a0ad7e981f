// hivt-map: tiled lane stores of OSM extracts, for regions too large to load whole.
//
//   hivt-map build --osm FILE --out DIR --utm-zone Z --origin-lat LAT --origin-lon LON
//                  [--name NAME] [--tile-size-m 2000]
//   hivt-map info --store DIR
//
// build reads the extract, builds its lanes in the frame {zone Z, origin LAT/LON} with the
// server's options (RegionCacheOptions().region) and writes the store to DIR atomically. Exit 0
// on success, 1 on failure, 2 on usage errors.
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <absl/strings/str_format.h>

#include "geo/utm_frame.h"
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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hivt-map: tiled lane stores of OSM extracts"};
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
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& error) {
    const int code = app.exit(error);
    return code == 0 ? kExitOk : kExitUsage;
  }
  if (build_command->parsed()) return Build(build);
  return Info(store);
}
