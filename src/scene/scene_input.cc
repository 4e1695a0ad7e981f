#include "scene/scene_input.h"

#include <utility>

namespace hivt::scene {
namespace {

template <typename Enum>
using NamedValue = std::pair<Enum, std::string_view>;

constexpr NamedValue<ObjectType> kObjectTypeNames[] = {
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

constexpr NamedValue<MapSource> kMapSourceNames[] = {
    {MapSource::kHd, "hd"},     {MapSource::kOsm, "osm"},           {MapSource::kNone, "none"},
    {MapSource::kAuto, "auto"}, {MapSource::kLanelet2, "lanelet2"},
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

template <typename Enum, size_t N>
std::string_view NameIn(const NamedValue<Enum> (&table)[N], Enum value,
                        std::string_view otherwise) {
  for (const auto& [entry, name] : table) {
    if (entry == value) return name;
  }
  return otherwise;
}

template <typename Enum, size_t N>
std::optional<Enum> ValueIn(const NamedValue<Enum> (&table)[N], std::string_view name) {
  for (const auto& [entry, entry_name] : table) {
    if (entry_name == name) return entry;
  }
  return std::nullopt;
}

}  // namespace

std::string_view ObjectTypeName(ObjectType type) {
  return NameIn(kObjectTypeNames, type, "unknown");
}

std::optional<ObjectType> ObjectTypeFromName(std::string_view name) {
  return ValueIn(kObjectTypeNames, name);
}

std::string_view CityCode(City city) { return kCityNames[static_cast<int>(city)].code; }
std::string_view CityName(City city) { return kCityNames[static_cast<int>(city)].name; }

std::optional<City> CityFromCodeOrName(std::string_view code_or_name) {
  for (const CityNames& names : kCityNames) {
    if (names.code == code_or_name || names.name == code_or_name) return names.city;
  }
  return std::nullopt;
}

std::string_view MapSourceName(MapSource source) { return NameIn(kMapSourceNames, source, "none"); }

std::optional<MapSource> MapSourceFromName(std::string_view name) {
  return ValueIn(kMapSourceNames, name);
}

}  // namespace hivt::scene
