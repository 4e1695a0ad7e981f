// The shortest decimal text that reads back as the same double: what Python's repr writes, and
// what carries a coordinate through text (PROJ pipelines, OSM tags) bit for bit. absl::StrCat keeps
// only 6 significant digits.
#pragma once

#include <string>

namespace hivt {

std::string ShortestDecimal(double value);

}  // namespace hivt
