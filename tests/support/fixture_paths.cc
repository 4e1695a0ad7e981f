#include "support/fixture_paths.h"

#include <algorithm>
#include <optional>
#include <system_error>

#include <absl/strings/str_cat.h>
#include <absl/strings/str_join.h>

#include "common/paths.h"
#include "support/ci_skips.h"

namespace hivt::testing {
namespace {

// What the repository carries of the shared root, as path prefixes: tests/fixtures mirrors
// fixtures/, and data/ holds the scenes of data/av2 and data/av2_sensor in one folder, the OSM
// files of data/osm/<kind>/ in another and the Lanelet2 maps of data/lanelet2, byte for byte.
struct RepositoryCopy {
  std::string_view shared_prefix;
  std::string_view repository_prefix;
};
constexpr RepositoryCopy kRepositoryCopies[] = {
    {"fixtures/", "tests/fixtures/"},     {"data/av2/", "data/scenes/"},
    {"data/av2_sensor/", "data/scenes/"}, {"data/osm/real/", "data/osm/"},
    {"data/osm/navmap/", "data/osm/"},    {"data/osm/derived/", "data/osm/"},
    {"data/lanelet2/", "data/lanelet2/"},
};

std::optional<std::filesystem::path> RepositoryPath(std::string_view relative) {
  for (const RepositoryCopy& copy : kRepositoryCopies) {
    if (relative.compare(0, copy.shared_prefix.size(), copy.shared_prefix) != 0) continue;
    std::filesystem::path path = SourceDir() / copy.repository_prefix;
    path += relative.substr(copy.shared_prefix.size());
    if (std::filesystem::exists(path)) return path;
  }
  return std::nullopt;
}

}  // namespace

std::filesystem::path FixturePath(std::string_view relative) {
  std::filesystem::path shared = SharedPath(relative);
  if (std::filesystem::exists(shared)) return shared;
  return RepositoryPath(relative).value_or(shared);
}

bool IsBundledFixture(std::string_view relative) {
  return !std::filesystem::exists(SharedPath(relative)) && RepositoryPath(relative).has_value();
}

std::vector<std::string> FixtureDirectories(std::string_view relative, std::string_view marker) {
  std::vector<std::string> names;
  std::error_code error;
  for (const auto& entry : std::filesystem::directory_iterator(FixturePath(relative), error)) {
    if (entry.is_directory() && std::filesystem::exists(entry.path() / marker)) {
      names.push_back(entry.path().filename().string());
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

::testing::AssertionResult HoldsTheFixtureSet(std::string_view relative, std::string_view marker,
                                              std::vector<std::string> full_set) {
  std::sort(full_set.begin(), full_set.end());
  const std::vector<std::string> found = FixtureDirectories(relative, marker);
  const bool bundled = IsBundledFixture(relative);
  const std::string holds =
      absl::StrCat(FixturePath(relative).string(), " holds [", absl::StrJoin(found, ", "), "]");
  if (!bundled || RunningInCi()) {
    if (found == full_set) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure()
           << holds << ", not every one of [" << absl::StrJoin(full_set, ", ") << "]"
           << (bundled ? " (CI runs with the shared fixtures: set HIVT_SHARED_DIR)" : "");
  }
  if (!found.empty() &&
      std::includes(full_set.begin(), full_set.end(), found.begin(), found.end())) {
    return ::testing::AssertionSuccess();
  }
  return ::testing::AssertionFailure() << "the bundled subset " << holds << ", not a part of ["
                                       << absl::StrJoin(full_set, ", ") << "]";
}

std::vector<std::string> OsmFixtureSceneNames() {
  return {

      "0a1e6f0a-1817-4a98-b02e-db8c9327d151",      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s000",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s010", "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s020",
      "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s030", "3b3570b4-7b0b-3268-a571-b0889dbf40b6_s040",
      "3bffdcff-c3a7-38b6-a0f2-64196d130958_s000", "3bffdcff-c3a7-38b6-a0f2-64196d130958_s010",
      "3bffdcff-c3a7-38b6-a0f2-64196d130958_s020", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s000",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s010", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s020",
      "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s030", "7fab2350-7eaf-3b7e-a39d-6937a4c1bede_s040",
  };
}

}  // namespace hivt::testing
