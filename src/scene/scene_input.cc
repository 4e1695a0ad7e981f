#include "scene/scene_input.h"

#include <utility>

namespace hivt::scene {
namespace {

constexpr std::pair<ObjectType, std::string_view> kObjectTypeNames[] = {
    {ObjectType::kVehicle, "vehicle"},
    {ObjectType::kPedestrian, "pedestrian"},
    {ObjectType::kMotorcyclist, "motorcyclist"},
    {ObjectType::kCyclist, "cyclist"},
    {ObjectType::kBus, "bus"},
    {ObjectType::kStatic, "static"},
    {ObjectType::kBackground, "background"},
    {ObjectType::kConstruction, "construction"},
    {ObjectType::kRiderlessBicycle, "riderless_bicycle"},
    {ObjectType::kUnknown, "unknown"},
};

struct CityNames {
  City city;
  std::string_view code;
  std::string_view name;
};
constexpr CityNames kCityNames[] = {
    {City::kAustin, "ATX", "austin"},         {City::kDearborn, "DTW", "dearborn"},
    {City::kMiami, "MIA", "miami"},           {City::kPaloAlto, "PAO", "palo-alto"},
    {City::kPittsburgh, "PIT", "pittsburgh"}, {City::kWashingtonDc, "WDC", "washington-dc"},
};

}  // namespace

std::string_view ObjectTypeName(ObjectType type) {
  for (const auto& [value, name] : kObjectTypeNames) {
    if (value == type) return name;
  }
  return "unknown";
}

std::optional<ObjectType> ObjectTypeFromName(std::string_view name) {
  for (const auto& [value, type_name] : kObjectTypeNames) {
    if (type_name == name) return value;
  }
  return std::nullopt;
}

std::string_view CityCode(City city) { return kCityNames[static_cast<int>(city)].code; }
std::string_view CityName(City city) { return kCityNames[static_cast<int>(city)].name; }

std::optional<City> CityFromCodeOrName(std::string_view code_or_name) {
  for (const CityNames& names : kCityNames) {
    if (names.code == code_or_name || names.name == code_or_name) return names.city;
  }
  return std::nullopt;
}

std::string_view MapSourceName(MapSource source) {
  switch (source) {
    case MapSource::kHd:
      return "hd";
    case MapSource::kOsm:
      return "osm";
    case MapSource::kNone:
      return "none";
    case MapSource::kAuto:
      return "auto";
  }
  return "none";
}

}  // namespace hivt::scene
