// A tiled lane store file (DIR/lanes.hvts, map/tiled_lane_store_format.h) through Open and
// queries that map its tiles: a truncated or corrupt store must fail with a status, never crash.
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "fuzz_target.h"
#include "map/tiled_lane_store.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                           ("tiled_lane_store_fuzzer." + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  {
    std::ofstream out(hivt::map::TiledLaneStore::StoreFile(dir),
                      std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  absl::StatusOr<std::unique_ptr<hivt::map::TiledLaneStore>> store =
      hivt::map::TiledLaneStore::Open(dir, {/*memory_budget_bytes=*/1 << 20});
  if (!store.ok()) return 0;
  const hivt::map::CityBox& box = (*store)->Info().bbox_city;
  const std::vector<hivt::map::Point2> points = {
      {box.min_x_m, box.min_y_m},
      {(box.min_x_m + box.max_x_m) / 2, (box.min_y_m + box.max_y_m) / 2},
      {box.max_x_m, box.max_y_m}};
  // Small stores only: a query's work grows with the tiles it reads.
  if ((*store)->Info().tiles_total <= 64) (void)(*store)->LaneSegmentsNear(points, 300.0);
  (void)(*store)->Usage();
  return 0;
}
