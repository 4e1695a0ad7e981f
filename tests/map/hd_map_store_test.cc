// Tests for map/hd_map_store: preloading, content keys, the LRU budget and concurrent use.
#include "map/hd_map_store.h"

#include <filesystem>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <absl/strings/str_cat.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "common/error_reason.h"
#include "common/mutex.h"
#include "support/fixture_paths.h"

namespace hivt::map {
namespace {

using ::hivt::testing::FixturePath;
using ::testing::HasSubstr;
using ::testing::StartsWith;

// A one-lane archive; `lane_id` changes the content (and so the content key).
std::string LaneJson(int lane_id, int num_boundary_points = 2) {
  std::string boundary;
  for (int i = 0; i < num_boundary_points; ++i) {
    absl::StrAppend(&boundary, i == 0 ? "" : ",", "{\"x\":", i, ",\"y\":0,\"z\":0}");
  }
  return absl::StrCat("{\"lane_segments\":{\"", lane_id, "\":{\"id\":", lane_id,
                      ",\"is_intersection\":false,\"lane_type\":\"VEHICLE\",",
                      "\"left_lane_boundary\":[", boundary, "],\"right_lane_boundary\":[", boundary,
                      "],\"successors\":[],\"predecessors\":[]}}}");
}

// What the store counts for an inline map: the parsed map and the JSON it keeps.
int64_t BytesOf(const std::string& json) {
  absl::StatusOr<HdMap> map = ParseHdMapJson(json);
  EXPECT_TRUE(map.ok()) << map.status();
  return static_cast<int64_t>(map->ApproximateBytes() + json.size());
}

std::unique_ptr<HdMapStore> StoreWithBudget(int64_t bytes) {
  HdMapStoreOptions options;
  options.memory_budget_bytes = bytes;
  absl::StatusOr<std::unique_ptr<HdMapStore>> store = HdMapStore::Create(options);
  EXPECT_TRUE(store.ok()) << store.status();
  return *std::move(store);
}

TEST(HdMapStoreTest, PreloadsEachArchiveOfADirectoryUnderItsLogId) {
  const std::filesystem::path dir = FixturePath("data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared data missing: " << dir;
  std::unique_ptr<HdMapStore> store = StoreWithBudget(int64_t{64} << 20);
  ASSERT_TRUE(store->PreloadDirectory(dir).ok());
  absl::StatusOr<std::shared_ptr<const HdMap>> map =
      store->Get("0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ((*map)->lane_segments.size(), 71u);
  const HdMapStore::Stats stats = store->GetStats();
  EXPECT_EQ(stats.num_pinned, 1u);
  EXPECT_EQ(stats.resident_bytes, static_cast<int64_t>((*map)->ApproximateBytes()));
}

TEST(HdMapStoreTest, IdentifiesASensorLogArchiveByItsLogIdWithoutTheCitySuffix) {
  const std::filesystem::path dir =
      FixturePath("data/av2_sensor/3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000");
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared data missing: " << dir;
  std::unique_ptr<HdMapStore> store = StoreWithBudget(int64_t{64} << 20);
  ASSERT_TRUE(store->PreloadDirectory(dir).ok());
  EXPECT_TRUE(store->Get("3b3570b4-7b0b-3268-a571-b0889dbf40b6").ok());
}

TEST(HdMapStoreTest, FailsToPreloadAMissingDirectory) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  EXPECT_EQ(store->PreloadDirectory("/nonexistent/maps").code(), absl::StatusCode::kNotFound);
}

TEST(HdMapStoreTest, FailsToPreloadMapsOverTheBudget) {
  const std::filesystem::path dir = FixturePath("data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared data missing: " << dir;
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1024);
  EXPECT_EQ(store->PreloadDirectory(dir).code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(store->GetStats().num_maps, 0u);
}

TEST(HdMapStoreTest, ReportsAnUnknownIdAsMapUnavailable) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<std::shared_ptr<const HdMap>> map = store->Get("nope");
  EXPECT_EQ(map.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ReasonOf(map.status()), ErrorReason::kMapUnavailable);
}

TEST(HdMapStoreTest, KeysAnInlineMapWithoutIdByItsContentDigest) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> inserted = store->Insert(LaneJson(1));
  ASSERT_TRUE(inserted.ok()) << inserted.status();
  EXPECT_THAT(inserted->map_id, StartsWith("sha256:"));
  EXPECT_EQ(inserted->map_id.size(), 7u + 64u);
  EXPECT_EQ(inserted->map_id, HdMapStore::ContentKey(LaneJson(1)));
  absl::StatusOr<std::shared_ptr<const HdMap>> again = store->Get(inserted->map_id);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->get(), inserted->map.get());
}

TEST(HdMapStoreTest, ReturnsTheStoredMapForTheSameBytesWithoutParsingAgain) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> first = store->Insert(LaneJson(1), "log-a");
  absl::StatusOr<HdMapStore::Inserted> second = store->Insert(LaneJson(1), "log-a");
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->map.get(), second->map.get());
  EXPECT_EQ(store->GetStats().num_maps, 1u);
}

TEST(HdMapStoreTest, RecognisesInlineBytesItHoldsWithoutHashingOrParsingThemAgain) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> first = store->Insert(LaneJson(1));
  absl::StatusOr<HdMapStore::Inserted> second = store->Insert(LaneJson(1));
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_TRUE(first->parsed);
  EXPECT_FALSE(second->parsed);
  EXPECT_EQ(second->map_id, first->map_id);
  EXPECT_EQ(second->map.get(), first->map.get());
  EXPECT_EQ(store->GetStats().inline_digests, 1) << "the second Insert hashed the map again";
}

TEST(HdMapStoreTest, RecognisesBytesSentAgainUnderTheirIdWithoutHashingThem) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  ASSERT_TRUE(store->Insert(LaneJson(1), "log-a").ok());
  absl::StatusOr<HdMapStore::Inserted> again = store->Insert(LaneJson(1), "log-a");
  ASSERT_TRUE(again.ok());
  EXPECT_FALSE(again->parsed);
  EXPECT_EQ(again->map_id, "log-a");
  EXPECT_EQ(store->GetStats().inline_digests, 1);
}

TEST(HdMapStoreTest, ParsesDifferentBytesOfTheSameLengthEachOnTheirOwn) {
  ASSERT_EQ(LaneJson(1).size(), LaneJson(2).size());
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> one = store->Insert(LaneJson(1));
  absl::StatusOr<HdMapStore::Inserted> two = store->Insert(LaneJson(2));
  ASSERT_TRUE(one.ok() && two.ok());
  EXPECT_TRUE(two->parsed);
  EXPECT_NE(two->map_id, one->map_id);
  EXPECT_EQ(one->map->lane_segments[0].id, 1);
  EXPECT_EQ(two->map->lane_segments[0].id, 2);
  EXPECT_EQ(store->GetStats().inline_digests, 2);
}

TEST(HdMapStoreTest, CountsTheJsonItKeepsOfAnInlineMapInTheBudget) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> inserted = store->Insert(LaneJson(1, 50));
  ASSERT_TRUE(inserted.ok());
  EXPECT_EQ(store->GetStats().resident_bytes,
            static_cast<int64_t>(inserted->map->ApproximateBytes() + LaneJson(1, 50).size()));
}

TEST(HdMapStoreTest, ReturnsAnInlineMapByTheContentIdItWasStoredUnder) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> inserted = store->Insert(LaneJson(1));
  ASSERT_TRUE(inserted.ok());
  ASSERT_TRUE(HdMapStore::IsContentId(inserted->map_id)) << inserted->map_id;
  absl::StatusOr<std::shared_ptr<const HdMap>> map = store->GetByContentId(inserted->map_id);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ(map->get(), inserted->map.get());
}

TEST(HdMapStoreTest, HoldsNoContentIdOfAnEvictedMapAndParsesItsBytesWhenSentAgain) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(BytesOf(LaneJson(1)));
  absl::StatusOr<HdMapStore::Inserted> evicted = store->Insert(LaneJson(1));
  ASSERT_TRUE(evicted.ok());
  ASSERT_TRUE(store->Insert(LaneJson(2)).ok());
  absl::StatusOr<std::shared_ptr<const HdMap>> map = store->GetByContentId(evicted->map_id);
  EXPECT_EQ(map.status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(ReasonOf(map.status()), ErrorReason::kMapUnavailable);
  EXPECT_THAT(map.status().message(), HasSubstr(evicted->map_id + " not held"));
  absl::StatusOr<HdMapStore::Inserted> resent = store->Insert(LaneJson(1));
  ASSERT_TRUE(resent.ok());
  EXPECT_TRUE(resent->parsed);
  EXPECT_EQ(resent->map->lane_segments[0].id, 1);
}

TEST(HdMapStoreTest, AnswersNoContentIdWithAMapACallerStoredUnderThatIdAsAName) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  const std::string content_id = HdMapStore::ContentKey(LaneJson(1));
  ASSERT_TRUE(store->Insert(LaneJson(1)).ok());
  ASSERT_TRUE(store->Insert(LaneJson(2), content_id).ok());  // replaces it under that key
  EXPECT_EQ(store->GetByContentId(content_id).status().code(), absl::StatusCode::kNotFound);

  absl::StatusOr<HdMapStore::Inserted> genuine = store->Insert(LaneJson(1));
  ASSERT_TRUE(genuine.ok());
  EXPECT_TRUE(genuine->parsed);
  EXPECT_EQ(genuine->map->lane_segments[0].id, 1);
  absl::StatusOr<std::shared_ptr<const HdMap>> map = store->GetByContentId(content_id);
  ASSERT_TRUE(map.ok()) << map.status();
  EXPECT_EQ((*map)->lane_segments[0].id, 1);
}

TEST(HdMapStoreTest, TellsAContentIdByItsPrefixAndSixtyFourLowerCaseHexDigits) {
  const std::string hex(64, 'a');
  EXPECT_TRUE(HdMapStore::IsContentId("sha256:" + hex));
  EXPECT_TRUE(HdMapStore::IsContentId(HdMapStore::ContentKey("{}")));
  EXPECT_FALSE(HdMapStore::IsContentId(hex));
  EXPECT_FALSE(HdMapStore::IsContentId("sha256:" + std::string(64, 'A')));
  EXPECT_FALSE(HdMapStore::IsContentId("sha256:" + hex.substr(1)));
  EXPECT_FALSE(HdMapStore::IsContentId("sha256:" + hex + "0"));
  EXPECT_FALSE(HdMapStore::IsContentId("sha256:" + hex.substr(1) + "g"));
}

TEST(HdMapStoreTest, ReplacesAnInlineIdSentWithDifferentContent) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> first = store->Insert(LaneJson(1), "log-a");
  absl::StatusOr<HdMapStore::Inserted> second = store->Insert(LaneJson(2), "log-a");
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(second->map->lane_segments[0].id, 2);
  EXPECT_EQ(first->map->lane_segments[0].id, 1) << "the earlier holder keeps its map";
  EXPECT_EQ((*store->Get("log-a"))->lane_segments[0].id, 2);
  EXPECT_EQ(store->GetStats().resident_bytes, BytesOf(LaneJson(2)));
}

TEST(HdMapStoreTest, RefusesToReplaceAPreloadedMapWithAnInlineOne) {
  const std::filesystem::path dir = FixturePath("data/av2/0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << "shared data missing: " << dir;
  std::unique_ptr<HdMapStore> store = StoreWithBudget(int64_t{64} << 20);
  ASSERT_TRUE(store->PreloadDirectory(dir).ok());
  absl::StatusOr<HdMapStore::Inserted> inserted =
      store->Insert(LaneJson(1), "0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  EXPECT_EQ(inserted.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ((*store->Get("0a1e6f0a-1817-4a98-b02e-db8c9327d151"))->lane_segments.size(), 71u);
}

TEST(HdMapStoreTest, RejectsInlineJsonThatDoesNotParseAndKeepsTheStoreAsItWas) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(1 << 20);
  absl::StatusOr<HdMapStore::Inserted> inserted = store->Insert("{not json", "log-a");
  EXPECT_EQ(inserted.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReasonOf(inserted.status()), ErrorReason::kInvalidMap);
  EXPECT_EQ(store->GetStats().num_maps, 0u);
}

TEST(HdMapStoreTest, RejectsAnInlineMapLargerThanTheBudget) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(BytesOf(LaneJson(1)) - 1);
  absl::StatusOr<HdMapStore::Inserted> inserted = store->Insert(LaneJson(1));
  EXPECT_EQ(inserted.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(inserted.status().message(), HasSubstr("the map takes"));
}

TEST(HdMapStoreTest, EvictsTheLeastRecentlyUsedInlineMapWhenOverBudget) {
  // Room for exactly two of these equally sized maps.
  std::unique_ptr<HdMapStore> store = StoreWithBudget(2 * BytesOf(LaneJson(1)));
  ASSERT_TRUE(store->Insert(LaneJson(1), "a").ok());
  ASSERT_TRUE(store->Insert(LaneJson(2), "b").ok());
  ASSERT_TRUE(store->Get("a").ok());  // b is now the least recently used
  ASSERT_TRUE(store->Insert(LaneJson(3), "c").ok());
  EXPECT_TRUE(store->Get("a").ok());
  EXPECT_EQ(store->Get("b").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(store->Get("c").ok());
  EXPECT_LE(store->GetStats().resident_bytes, 2 * BytesOf(LaneJson(1)));
}

TEST(HdMapStoreTest, KeepsAnEvictedMapAliveForItsHolders) {
  std::unique_ptr<HdMapStore> store = StoreWithBudget(BytesOf(LaneJson(1)));
  absl::StatusOr<HdMapStore::Inserted> held = store->Insert(LaneJson(1), "a");
  ASSERT_TRUE(held.ok());
  ASSERT_TRUE(store->Insert(LaneJson(2), "b").ok());
  EXPECT_EQ(store->Get("a").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(held->map->lane_segments[0].id, 1);
}

TEST(HdMapStoreTest, StaysWithinBudgetUnderConcurrentInsertsAndGets) {
  const int64_t map_bytes = BytesOf(LaneJson(1));
  const int64_t budget = 3 * map_bytes;
  std::unique_ptr<HdMapStore> store = StoreWithBudget(budget);
  hivt::Notification start;
  constexpr int kThreads = 4;
  std::vector<std::thread> threads;
  threads.reserve(kThreads);
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      start.WaitForNotification();
      for (int i = 0; i < 200; ++i) {
        const int lane = (t * 7 + i) % 6 + 1;
        absl::StatusOr<HdMapStore::Inserted> inserted = store->Insert(LaneJson(lane));
        ASSERT_TRUE(inserted.ok()) << inserted.status();
        ASSERT_EQ(inserted->map->lane_segments[0].id, lane);
        absl::StatusOr<std::shared_ptr<const HdMap>> got = store->Get(inserted->map_id);
        if (got.ok()) {
          ASSERT_EQ((*got)->lane_segments[0].id, lane);
        }
        ASSERT_LE(store->GetStats().resident_bytes, budget);
      }
    });
  }
  start.Notify();
  for (std::thread& thread : threads) thread.join();
  const HdMapStore::Stats stats = store->GetStats();
  EXPECT_LE(stats.resident_bytes, budget);
  EXPECT_EQ(stats.resident_bytes, static_cast<int64_t>(stats.num_maps) * map_bytes);
}

}  // namespace
}  // namespace hivt::map
