// Where a test finds the reference fixtures and the data they name. The full set lives below the
// shared root (SharedDir(): $HIVT_SHARED_DIR, else ../shared); the repository carries a subset of
// its fixtures in tests/fixtures (README there) and its sample scenes and OSM files in data/, so
// that a clone without ../shared still checks every stage's numbers on a few scenes.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <gtest/gtest.h>

namespace hivt::testing {

// Where a test reads `relative`, a path below the shared root as the fixtures' meta.json files
// name their inputs ("fixtures/hivt/a_hivt64_av1_single", "data/av2/<scene>/scenario.csv"): the
// shared copy when it exists, else the repository's copy when it carries one (tests/fixtures/
// for fixtures/, data/ for the scenes and OSM files), else the shared path, for the test to name
// when it skips.
std::filesystem::path FixturePath(std::string_view relative);

// True when FixturePath(relative) is the repository's copy.
bool IsBundledFixture(std::string_view relative);

// The names of the directories below FixturePath(relative) that hold a file `marker` (one
// fixture case or scene each), sorted: the shared set when it is there, else the bundled subset.
std::vector<std::string> FixtureDirectories(std::string_view relative, std::string_view marker);

// Whether FixtureDirectories(relative, marker) are what they should be: every name of `full_set`
// (the list of the shared fixtures' README) when they come from the shared root, and always
// under CI, which runs with the shared data; a non-empty part of `full_set` when they are the
// bundled subset.
::testing::AssertionResult HoldsTheFixtureSet(std::string_view relative, std::string_view marker,
                                              std::vector<std::string> full_set);

// The scenes of the shared fixtures/osm (its README lists them).
std::vector<std::string> OsmFixtureSceneNames();

}  // namespace hivt::testing
