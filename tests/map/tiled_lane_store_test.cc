// Tests for map/tiled_lane_store: a tiled store answers every scene query with the segments of the
// whole-region LaneIndex, bit for bit and in order (scenes along every tile border of
// Liechtenstein, small tiles, a bundled extract, eviction under a tiny budget, concurrent
// readers), and a store that is truncated, corrupt, of another version or rebuilt says so.
#include "map/tiled_lane_store.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/paths.h"
#include "common/sha256.h"
#include "geo/utm_frame.h"
#include "map/osm_lanes.h"
#include "map/region_cache.h"
#include "map/tiled_lane_store_builder.h"
#include "osm_test_support.h"

namespace hivt::map {
namespace {

using ::testing::HasSubstr;

// What preprocessing asks for: the receptive field plus its candidate margin.
constexpr double kSceneRadiusM = 100.0 + 1e-6;

const std::filesystem::path kAustin = SourceDir() / "data/osm/austin_downtown_2020-03.osm.pbf";
const char kLiechtenstein[] = "data/osm/liechtenstein-2024-03-04.osm.pbf";  // bundled

geo::CityFrameParams VaduzFrame() {
  absl::StatusOr<geo::CityFrameParams> frame =
      geo::UtmFrameAt(geo::LonLat{9.52, 47.14}, 32, "liechtenstein");
  EXPECT_TRUE(frame.ok()) << frame.status();
  return *frame;
}

// The whole-region path: the lanes of the whole file and one LaneIndex over them.
LaneIndex WholeRegionIndex(const std::filesystem::path& file, const geo::CityFrameParams& params) {
  const OsmRegionOptions options = RegionCacheOptions().region;
  absl::StatusOr<std::unique_ptr<geo::CityFrame>> frame = geo::CityFrame::Create(params);
  EXPECT_TRUE(frame.ok()) << frame.status();
  absl::StatusOr<OsmLanes> lanes = LoadOsmLanes(file, **frame, options.lanes);
  EXPECT_TRUE(lanes.ok()) << lanes.status();
  absl::StatusOr<LaneIndex> index = LaneIndex::Build(lanes->polylines, options.index);
  EXPECT_TRUE(index.ok()) << index.status();
  return *std::move(index);
}

std::filesystem::path BuildStore(const std::filesystem::path& file,
                                 const geo::CityFrameParams& frame, double tile_size_m,
                                 const std::filesystem::path& dir) {
  TiledLaneStoreBuildOptions options;
  options.name = "test";
  options.tile_size_m = tile_size_m;
  options.region = RegionCacheOptions().region;
  absl::StatusOr<TiledLaneStoreBuildReport> report = BuildTiledLaneStore(file, frame, options, dir);
  EXPECT_TRUE(report.ok()) << report.status();
  return dir;
}

std::unique_ptr<TiledLaneStore> OpenStore(const std::filesystem::path& dir,
                                          int64_t budget_bytes = int64_t{1} << 30) {
  absl::StatusOr<std::unique_ptr<TiledLaneStore>> store =
      TiledLaneStore::Open(dir, TiledLaneStoreOptions{budget_bytes});
  EXPECT_TRUE(store.ok()) << store.status();
  return store.ok() ? *std::move(store) : nullptr;
}

uint64_t Bits(double value) {
  uint64_t bits = 0;
  std::memcpy(&bits, &value, sizeof(bits));
  return bits;
}

// Returns a description of the first difference, empty when both are equal bit for bit.
std::string Difference(const std::vector<LaneSegment>& whole,
                       const std::vector<LaneSegment>& tiled) {
  if (whole.size() != tiled.size()) {
    return absl::StrCat(whole.size(), " segments whole, ", tiled.size(), " tiled");
  }
  for (size_t s = 0; s < whole.size(); ++s) {
    const LaneSegment& a = whole[s];
    const LaneSegment& b = tiled[s];
    if (a.polyline_id != b.polyline_id || a.segment_index != b.segment_index ||
        Bits(a.start_city_m.x_m) != Bits(b.start_city_m.x_m) ||
        Bits(a.start_city_m.y_m) != Bits(b.start_city_m.y_m) ||
        Bits(a.end_city_m.x_m) != Bits(b.end_city_m.x_m) ||
        Bits(a.end_city_m.y_m) != Bits(b.end_city_m.y_m) ||
        a.is_intersection != b.is_intersection) {
      return absl::StrCat("segment ", s, ": way ", a.polyline_id, "/", a.segment_index,
                          " whole vs way ", b.polyline_id, "/", b.segment_index, " tiled");
    }
  }
  return "";
}

// A scene: a few agents within 40 m of `center`.
std::vector<Point2> SceneAround(const Point2& center, std::mt19937& random) {
  std::uniform_real_distribution<double> offset(-40.0, 40.0);
  std::vector<Point2> agents = {center};
  const int extra = std::uniform_int_distribution<int>(0, 4)(random);
  for (int i = 0; i < extra; ++i) {
    agents.push_back(Point2{center.x_m + offset(random), center.y_m + offset(random)});
  }
  return agents;
}

// Every scene gives the same segments from the store as from the whole-region index; the count
// of scenes that had lanes, so that a test sees it checked something.
int ExpectSameAnswers(const LaneIndex& whole, const LaneSource& tiled,
                      const std::vector<std::vector<Point2>>& scenes) {
  int with_lanes = 0;
  for (size_t i = 0; i < scenes.size(); ++i) {
    const std::vector<LaneSegment> expected =
        whole.Segments(whole.SegmentsNear(scenes[i], kSceneRadiusM));
    absl::StatusOr<std::vector<LaneSegment>> got = tiled.LaneSegmentsNear(scenes[i], kSceneRadiusM);
    if (!got.ok()) {
      ADD_FAILURE() << "scene " << i << ": " << got.status();
      return with_lanes;
    }
    const std::string difference = Difference(expected, *got);
    if (!difference.empty()) {
      ADD_FAILURE() << "scene " << i << " at (" << scenes[i][0].x_m << ", " << scenes[i][0].y_m
                    << "): " << difference;
      return with_lanes;
    }
    with_lanes += expected.empty() ? 0 : 1;
  }
  return with_lanes;
}

// `first`, `first + step`, ... up to `last` (integer-counted, so rounding cannot add a step).
std::vector<double> Steps(double first, double last, double step) {
  std::vector<double> values;
  for (int64_t i = 0; first + static_cast<double>(i) * step <= last; ++i) {
    values.push_back(first + static_cast<double>(i) * step);
  }
  return values;
}

// Scene centres on every tile border crossing the box, every `step_m` along it, at offsets up to
// 150 m either side of it.
std::vector<std::vector<Point2>> ScenesAlongBorders(const CityBox& box, double tile_size_m,
                                                    double step_m, std::mt19937& random) {
  const double offsets_m[] = {-150.0, -60.0, -5.0, -0.5, 0.0, 0.5, 5.0, 60.0, 150.0};
  std::vector<std::vector<Point2>> scenes;
  for (double x :
       Steps(std::ceil(box.min_x_m / tile_size_m) * tile_size_m, box.max_x_m, tile_size_m)) {
    for (double y : Steps(box.min_y_m, box.max_y_m, step_m)) {
      for (double offset : offsets_m) scenes.push_back(SceneAround({x + offset, y}, random));
    }
  }
  for (double y :
       Steps(std::ceil(box.min_y_m / tile_size_m) * tile_size_m, box.max_y_m, tile_size_m)) {
    for (double x : Steps(box.min_x_m, box.max_x_m, step_m)) {
      for (double offset : offsets_m) scenes.push_back(SceneAround({x, y + offset}, random));
    }
  }
  return scenes;
}

std::vector<std::vector<Point2>> RandomScenes(const CityBox& box, int count, std::mt19937& random) {
  std::uniform_real_distribution<double> x(box.min_x_m - 200.0, box.max_x_m + 200.0);
  std::uniform_real_distribution<double> y(box.min_y_m - 200.0, box.max_y_m + 200.0);
  std::vector<std::vector<Point2>> scenes;
  scenes.reserve(static_cast<size_t>(count));
  for (int i = 0; i < count; ++i) scenes.push_back(SceneAround({x(random), y(random)}, random));
  return scenes;
}

// The whole-region index and two stores of the bundled Liechtenstein extract, built once for the
// suite (they take seconds); `whole` is null when the file is missing.
struct LiechtensteinStores {
  std::filesystem::path file;
  std::unique_ptr<LaneIndex> whole;
  std::filesystem::path store_dir;  // 2 km tiles
  std::filesystem::path small_dir;  // 300 m tiles
};

const LiechtensteinStores& Liechtenstein() {
  static const LiechtensteinStores stores = [] {
    LiechtensteinStores built;
    built.file = SourceDir() / kLiechtenstein;
    if (!std::filesystem::exists(built.file)) return built;
    built.whole = std::make_unique<LaneIndex>(WholeRegionIndex(built.file, VaduzFrame()));
    const std::filesystem::path dir =
        std::filesystem::path(::testing::TempDir()) / "hivt_tiled_lane_store_liechtenstein";
    std::filesystem::remove_all(dir);
    built.store_dir = BuildStore(built.file, VaduzFrame(), 2000.0, dir / "2km");
    built.small_dir = BuildStore(built.file, VaduzFrame(), 300.0, dir / "300m");
    return built;
  }();
  return stores;
}

class LiechtensteinStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (Liechtenstein().whole == nullptr) {
      GTEST_SKIP() << "no " << Liechtenstein().file << " (the bundled extract of data/osm)";
    }
  }
  const LaneIndex& whole() const { return *Liechtenstein().whole; }
  const std::filesystem::path& store_dir() const { return Liechtenstein().store_dir; }
  const std::filesystem::path& small_dir() const { return Liechtenstein().small_dir; }
  const std::filesystem::path& file() const { return Liechtenstein().file; }
};

TEST_F(LiechtensteinStoreTest, ScenesNearEveryTileBorderGetTheWholeRegionsSegments) {
  std::unique_ptr<TiledLaneStore> store = OpenStore(store_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_GT(store->Info().tiles_total, 20);
  std::mt19937 random(1);
  const std::vector<std::vector<Point2>> scenes =
      ScenesAlongBorders(store->Info().bbox_city, store->Info().tile_size_m, 60.0, random);
  EXPECT_GT(ExpectSameAnswers(whole(), *store, scenes), 1000);
  std::vector<std::vector<Point2>> random_scenes =
      RandomScenes(store->Info().bbox_city, 500, random);
  EXPECT_GT(ExpectSameAnswers(whole(), *store, random_scenes), 50);
}

TEST_F(LiechtensteinStoreTest, SmallTilesCrossedByEverySceneStillGiveTheSameSegments) {
  std::unique_ptr<TiledLaneStore> store = OpenStore(small_dir());
  ASSERT_NE(store, nullptr);
  ASSERT_GT(store->Info().tiles_total, 500);
  std::mt19937 random(2);
  EXPECT_GT(ExpectSameAnswers(whole(), *store, RandomScenes(store->Info().bbox_city, 2000, random)),
            200);
}

TEST_F(LiechtensteinStoreTest, EvictionUnderATinyBudgetWithConcurrentReadersKeepsAnswersEqual) {
  std::unique_ptr<TiledLaneStore> store = OpenStore(small_dir(), /*budget_bytes=*/1);
  ASSERT_NE(store, nullptr);
  std::vector<std::thread> readers;
  readers.reserve(4);
  for (int r = 0; r < 4; ++r) {
    readers.emplace_back([&, r] {
      std::mt19937 random(10 + r);
      ExpectSameAnswers(whole(), *store, RandomScenes(store->Info().bbox_city, 150, random));
    });
  }
  for (std::thread& reader : readers) reader.join();
  const TiledLaneStoreUsage usage = store->Usage();
  EXPECT_LE(usage.tiles_mapped, 1) << "the budget holds one tile at most";
  EXPECT_GT(usage.tiles_evicted, 10);
  EXPECT_EQ(usage.tiles_loaded - usage.tiles_evicted, usage.tiles_mapped);
}

TEST_F(LiechtensteinStoreTest, SceneLanesHoldTheirTilesMappedBeyondTheBudget) {
  std::unique_ptr<TiledLaneStore> store = OpenStore(store_dir(), /*budget_bytes=*/1);
  ASSERT_NE(store, nullptr);
  // A tile corner near Vaduz (the frame's origin): the scene reads four tiles.
  const std::vector<Point2> scene = {{0.0, 0.0}, {-30.0, 20.0}};
  absl::StatusOr<std::shared_ptr<const LaneSource>> lanes = store->LanesNear(scene, kSceneRadiusM);
  ASSERT_TRUE(lanes.ok()) << lanes.status();
  const TiledLaneStoreUsage held = store->Usage();
  EXPECT_EQ(held.tiles_loaded, 4);
  EXPECT_EQ(held.tiles_mapped, 1) << "the budget keeps the newest tile only";
  std::mt19937 random(3);
  EXPECT_EQ(ExpectSameAnswers(whole(), **lanes, {scene, SceneAround(scene[0], random)}), 2);
  EXPECT_EQ(store->Usage().tiles_loaded, 4) << "the scene's own tiles answered it";
  lanes->reset();
  const TiledLaneStoreUsage released = store->Usage();
  EXPECT_LT(released.mapped_bytes, held.mapped_bytes) << "the other three are unmapped now";
  EXPECT_EQ(released.tiles_mapped, 1);
}

TEST_F(LiechtensteinStoreTest, TheHeaderDescribesTheRegionAndItsSource) {
  std::unique_ptr<TiledLaneStore> store = OpenStore(store_dir());
  ASSERT_NE(store, nullptr);
  const TiledLaneStoreInfo& info = store->Info();
  EXPECT_EQ(info.format_version, 1u);
  EXPECT_EQ(info.store_version.size(), 32u);
  EXPECT_EQ(info.name, "test");
  EXPECT_EQ(info.frame.utm_zone, 32);
  EXPECT_EQ(info.frame.origin_lat_deg, 47.14);
  EXPECT_EQ(info.frame.origin_easting_m, VaduzFrame().origin_easting_m);
  EXPECT_EQ(info.source_sha256, *FileSha256Hex(file()));
  EXPECT_EQ(info.source_bytes, static_cast<int64_t>(std::filesystem::file_size(file())));
  EXPECT_EQ(info.num_segments, whole().num_segments());
  EXPECT_EQ(info.lanes.spacing_m, RegionCacheOptions().region.lanes.spacing_m);
  EXPECT_GE(info.area.polygon.size(), 4u);
  EXPECT_LE(info.area.polygon.size(), kMaxAreaPoints);
  EXPECT_TRUE(info.area.Contains(geo::LonLat{9.52, 47.14})) << "Vaduz";
  EXPECT_LT(info.bbox_city.min_x_m, 0.0);
  EXPECT_GT(info.bbox_city.max_y_m, 0.0);
  EXPECT_EQ(store->Usage().tiles_mapped, 0) << "opening maps nothing";
}

class TiledLaneStoreTest : public ::testing::Test {
 protected:
  void SetUp() override {
    frame_ = *geo::FindAv2CityFrame("ATX");
    dir_ = testing::FreshTempDir() / "store";
    BuildStore(kAustin, frame_, 200.0, dir_);
  }
  std::filesystem::path file() const { return TiledLaneStore::StoreFile(dir_); }
  std::string Bytes() const { return testing::ReadFile(file()); }
  // Rewrites the store file through a new inode, as a fresh copy would be.
  void Rewrite(const std::string& bytes) const {
    std::filesystem::remove(file());
    testing::WriteFile(file(), bytes);
  }

  geo::CityFrameParams frame_;
  std::filesystem::path dir_;
};

TEST_F(TiledLaneStoreTest, ABundledExtractGivesTheWholeRegionsSegmentsEverywhere) {
  const LaneIndex whole = WholeRegionIndex(kAustin, frame_);
  std::unique_ptr<TiledLaneStore> store = OpenStore(dir_);
  ASSERT_NE(store, nullptr);
  ASSERT_GT(store->Info().tiles_total, 10);
  std::vector<std::vector<Point2>> scenes;
  const CityBox& box = store->Info().bbox_city;
  for (double y : Steps(box.min_y_m - 120.0, box.max_y_m + 120.0, 37.0)) {
    for (double x : Steps(box.min_x_m - 120.0, box.max_x_m + 120.0, 37.0)) {
      scenes.push_back({{x, y}});
    }
  }
  EXPECT_GT(ExpectSameAnswers(whole, *store, scenes), 100);
  // The lane index is a LaneSource too, with the same answer.
  std::vector<std::vector<Point2>> some;
  for (size_t i = 0; i < scenes.size(); i += 10) some.push_back(scenes[i]);
  EXPECT_GT(ExpectSameAnswers(whole, whole, some), 0);
  EXPECT_TRUE(store->LaneSegmentsNear(scenes[0], 0.0)->empty());
  EXPECT_TRUE(store->LaneSegmentsNear({{NAN, 0.0}}, 1e9)->empty());
  EXPECT_EQ(store->LaneSegmentsNear({{0.0, 0.0}}, 1e9)->size(),
            static_cast<size_t>(whole.num_segments()));
}

TEST_F(TiledLaneStoreTest, AMissingStoreIsNotFound) {
  absl::StatusOr<std::unique_ptr<TiledLaneStore>> store = TiledLaneStore::Open(dir_ / "absent");
  EXPECT_EQ(store.status().code(), absl::StatusCode::kNotFound);
}

TEST_F(TiledLaneStoreTest, ATruncatedStoreIsAnInvalidArgumentNamingTheFile) {
  const std::string bytes = Bytes();
  for (size_t size : {size_t{0}, size_t{10}, size_t{200}, bytes.size() / 2, bytes.size() - 1}) {
    Rewrite(bytes.substr(0, size));
    absl::StatusOr<std::unique_ptr<TiledLaneStore>> store = TiledLaneStore::Open(dir_);
    ASSERT_EQ(store.status().code(), absl::StatusCode::kInvalidArgument) << size;
    EXPECT_THAT(store.status().message(), HasSubstr(file().string())) << size;
  }
  Rewrite(bytes.substr(0, bytes.size() / 2));
  EXPECT_THAT(TiledLaneStore::Open(dir_).status().message(), HasSubstr("truncated"));
}

TEST_F(TiledLaneStoreTest, ACorruptHeaderOrMagicIsAnInvalidArgument) {
  const std::string bytes = Bytes();
  std::string corrupt = bytes;
  corrupt[60] ^= 0x10;
  Rewrite(corrupt);
  EXPECT_THAT(TiledLaneStore::Open(dir_).status().message(), HasSubstr("header checksum"));
  corrupt = bytes;
  corrupt[0] = 'X';
  Rewrite(corrupt);
  EXPECT_THAT(TiledLaneStore::Open(dir_).status().message(), HasSubstr("magic"));
  Rewrite("not a lane store at all, just some text long enough for a header");
  EXPECT_EQ(TiledLaneStore::Open(dir_).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(TiledLaneStoreTest, AStoreOfAnotherFormatVersionAsksForARebuild) {
  std::string bytes = Bytes();
  const uint32_t version = 2;
  std::memcpy(bytes.data() + 8, &version, sizeof(version));
  Rewrite(bytes);
  absl::Status status = TiledLaneStore::Open(dir_).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("format version 2"));
  EXPECT_THAT(status.message(), HasSubstr("hivt-map build"));
}

TEST_F(TiledLaneStoreTest, ACorruptTileFailsTheQueriesThatReadItOnly) {
  std::unique_ptr<TiledLaneStore> intact = OpenStore(dir_);
  ASSERT_NE(intact, nullptr);
  const CityBox box = intact->Info().bbox_city;
  std::string bytes = Bytes();
  bytes[bytes.size() - 100] ^= 0x01;  // inside the last tile: the north-east corner
  Rewrite(bytes);
  std::unique_ptr<TiledLaneStore> store = OpenStore(dir_);
  ASSERT_NE(store, nullptr) << "the header and directory are intact";
  absl::StatusOr<std::vector<LaneSegment>> everything = store->LaneSegmentsNear({{0, 0}}, 1e9);
  EXPECT_EQ(everything.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(everything.status().message(), HasSubstr("checksum mismatch"));
  EXPECT_THAT(everything.status().message(), HasSubstr(file().string()));
  EXPECT_TRUE(store->LaneSegmentsNear({{box.min_x_m, box.min_y_m}}, 50.0).ok())
      << "a tile far from the corrupt one still answers";
}

TEST_F(TiledLaneStoreTest, ARebuiltStoreHasANewVersionWhileAnOpenStoreKeepsReadingTheOld) {
  std::unique_ptr<TiledLaneStore> open = OpenStore(dir_);
  ASSERT_NE(open, nullptr);
  const std::string before = open->Info().store_version;
  BuildStore(kAustin, frame_, 200.0, dir_);
  absl::StatusOr<TiledLaneStoreInfo> now = TiledLaneStore::ReadInfo(dir_);
  ASSERT_TRUE(now.ok()) << now.status();
  EXPECT_NE(now->store_version, before);
  EXPECT_EQ(now->source_sha256, open->Info().source_sha256);
  const LaneIndex whole = WholeRegionIndex(kAustin, frame_);
  const Point2 center{(now->bbox_city.min_x_m + now->bbox_city.max_x_m) / 2,
                      (now->bbox_city.min_y_m + now->bbox_city.max_y_m) / 2};
  EXPECT_EQ(ExpectSameAnswers(whole, *open, {{center}}), 1) << "the old file, still open";
  std::vector<std::string> left;
  for (const auto& entry : std::filesystem::directory_iterator(dir_.parent_path())) {
    left.push_back(entry.path().filename().string());
  }
  EXPECT_THAT(left, ::testing::ElementsAre("store")) << "no staging directory left behind";
}

TEST_F(TiledLaneStoreTest, ADirectoryThatIsNotAStoreIsNotReplaced) {
  const std::filesystem::path other = dir_.parent_path() / "other";
  std::filesystem::create_directories(other);
  testing::WriteFile(other / "keep.txt", "mine");
  TiledLaneStoreBuildOptions options;
  absl::Status status = BuildTiledLaneStore(kAustin, frame_, options, other).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_TRUE(std::filesystem::exists(other / "keep.txt"));
}

}  // namespace
}  // namespace hivt::map
