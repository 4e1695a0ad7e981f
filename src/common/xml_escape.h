// Text for an XML attribute or element (SVG, OSM XML): &, <, > and " as entities.
#pragma once

#include <string>

#include <absl/strings/string_view.h>

namespace hivt {

std::string XmlEscape(absl::string_view text);

}  // namespace hivt
