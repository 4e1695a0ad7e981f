// Tests for scene/scene_dir: which directories are scenes (at the root, below it, to a depth, not
// inside another scene, through links, sorted), which file is a scene's HD map, and what
// ReadSceneDir reads.
#include "scene/scene_dir.h"

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "common/paths.h"

namespace hivt::scene {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

const fs::path kBundledScene = SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";

class SceneDirTest : public ::testing::Test {
 protected:
  SceneDirTest()
      : root_(fs::temp_directory_path() / ("hivt_scene_dir_" + std::to_string(getpid()))) {
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  ~SceneDirTest() override { fs::remove_all(root_); }

  // A scene directory at `relative` with the bundled scene's scenario.csv.
  fs::path Scene(const std::string& relative) const {
    const fs::path dir = root_ / relative;
    fs::create_directories(dir);
    fs::copy_file(kBundledScene / kScenarioFileName, dir / kScenarioFileName);
    return dir;
  }
  void Touch(const fs::path& file) const { std::ofstream(file) << "{}"; }

  const fs::path root_;
};

TEST_F(SceneDirTest, FindsEveryScenePathBelowTheRootSorted) {
  const fs::path b = Scene("set/b");
  const fs::path a = Scene("set/a");
  const fs::path deep = Scene("other/x/y/z");
  fs::create_directories(root_ / "empty/dir");
  absl::StatusOr<std::vector<fs::path>> found = FindSceneDirs(root_);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_THAT(*found, ElementsAre(deep, a, b));
}

TEST_F(SceneDirTest, TheRootMayBeASceneAndASceneIsNotSearchedFurther) {
  Scene("");
  Scene("inner");
  absl::StatusOr<std::vector<fs::path>> found = FindSceneDirs(root_);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_THAT(*found, ElementsAre(root_));
}

TEST_F(SceneDirTest, MaxDepthOneFindsTheRootOrItsChildrenOnly) {
  const fs::path child = Scene("child");
  Scene("nested/grandchild");
  absl::StatusOr<std::vector<fs::path>> found = FindSceneDirs(root_, /*max_depth=*/1);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_THAT(*found, ElementsAre(child));
  found = FindSceneDirs(child, /*max_depth=*/1);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_THAT(*found, ElementsAre(child));
}

TEST_F(SceneDirTest, FollowsDirectoryLinks) {
  const fs::path real = Scene("real/scene");
  fs::create_directories(root_ / "view");
  fs::create_directory_symlink(root_ / "real", root_ / "view/linked");
  absl::StatusOr<std::vector<fs::path>> found = FindSceneDirs(root_ / "view");
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_THAT(*found, ElementsAre(root_ / "view/linked/scene"));
  EXPECT_TRUE(fs::equivalent(found->front(), real));
}

TEST_F(SceneDirTest, ARootThatIsNoDirectoryIsNotFound) {
  absl::StatusOr<std::vector<fs::path>> found = FindSceneDirs(root_ / "nowhere");
  EXPECT_EQ(found.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(found.status().message()), HasSubstr("nowhere: no scene directory"));
}

TEST_F(SceneDirTest, TheHdMapIsTheOneLogMapArchive) {
  const fs::path dir = Scene("s");
  Touch(dir / "map.json");                                 // not an archive's name
  fs::create_directory(dir / "log_map_archive_dir.json");  // not a file
  absl::StatusOr<fs::path> none = FindHdMapFile(dir);
  EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(none.status().message()), HasSubstr("log_map_archive_*.json"));

  Touch(dir / "log_map_archive_b.json");
  absl::StatusOr<fs::path> one = FindHdMapFile(dir);
  ASSERT_TRUE(one.ok()) << one.status();
  EXPECT_EQ(*one, dir / "log_map_archive_b.json");

  Touch(dir / "log_map_archive_a.json");
  absl::StatusOr<fs::path> two = FindHdMapFile(dir);
  EXPECT_EQ(two.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(two.status().message()),
              HasSubstr("2 log_map_archive_*.json files (log_map_archive_a.json, "
                        "log_map_archive_b.json, ...)"));
}

TEST_F(SceneDirTest, AMapLinkCountsAsTheScenesMap) {
  // hivt-synth-traffic links the archive its scenes were drawn on.
  const fs::path dir = Scene("synthetic");
  const fs::path archive =
      kBundledScene / "log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json";
  fs::create_symlink(archive, dir / archive.filename());
  absl::StatusOr<fs::path> found = FindHdMapFile(dir);
  ASSERT_TRUE(found.ok()) << found.status();
  EXPECT_EQ(*found, dir / archive.filename());
}

TEST_F(SceneDirTest, ReadsTheScenarioAndWhereItsMapIs) {
  absl::StatusOr<SceneDir> bundled = ReadSceneDir(kBundledScene);
  ASSERT_TRUE(bundled.ok()) << bundled.status();
  EXPECT_EQ(bundled->scenario.scenario_id, "0a1e6f0a-1817-4a98-b02e-db8c9327d151");
  EXPECT_EQ(bundled->hd_map_file,
            kBundledScene / "log_map_archive_0a1e6f0a-1817-4a98-b02e-db8c9327d151.json");

  const fs::path without_map = Scene("no_map");
  absl::StatusOr<SceneDir> read = ReadSceneDir(without_map);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_FALSE(read->hd_map_file.has_value());

  Touch(without_map / "log_map_archive_a.json");
  Touch(without_map / "log_map_archive_b.json");
  EXPECT_EQ(ReadSceneDir(without_map).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ReadSceneDir(root_ / "nowhere").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace hivt::scene
