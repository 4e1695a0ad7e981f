#include "server/server_config.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <optional>
#include <set>
#include <thread>
#include <utility>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_join.h>
#include <absl/strings/str_split.h>
#include <yaml-cpp/yaml.h>

#include "common/config_reader.h"
#include "common/paths.h"
#include "common/status_macros.h"
#include "geo/city_frame.h"
#include "geo/utm_frame.h"
#include "map/region_area.h"

namespace hivt::server {

serving::HivtPredictorOptions BundledHivtOptions() {
  const std::filesystem::path models = AssetsDir() / "models";
  serving::HivtPredictorOptions hivt;
  hivt.hd.dir = models / "hivt64-hd";
  hivt.osm.emplace().dir = models / "hivt64-osm";
  hivt.none.emplace().dir = models / "hivt64-nomap";
  return hivt;
}

// The bundled region outside the AV2 cities, Liechtenstein, has its frame's origin pinned in
// Vaduz (data/README.md).
constexpr geo::LonLat kVaduz{9.521, 47.141};

map::RegionCacheOptions BundledOsmOptions() {
  const std::filesystem::path osm = AssetsDir() / "data/osm";
  map::RegionCacheOptions options;
  options.regions = {{"ATX", osm / "austin_downtown_2020-03.osm.pbf"},
                     {"MIA", osm / "mia_edgewater.navmap.osm"},
                     {"PIT", osm / "pit_bloomfield.navmap.osm"},
                     {"liechtenstein", osm / "liechtenstein-2024-03-04.osm.pbf",
                      *geo::UtmFrameAt(kVaduz, 32, "liechtenstein")}};
  return options;
}

int RuntimeOptions::IntraOpThreads(int cores, int workers) const {
  if (intra_op_threads > 0) return intra_op_threads;
  return std::max(1, cores / std::max(1, workers));
}

int HardwareCores() { return static_cast<int>(std::max(1u, std::thread::hardware_concurrency())); }

HostPort SplitHostPort(absl::string_view address) {
  const size_t colon = address.rfind(':');
  if (colon == absl::string_view::npos) return {std::string(address), ""};
  return {std::string(address.substr(0, colon)), std::string(address.substr(colon + 1))};
}

namespace {

// The predictor keys that described a model in the config before model directories did
// (predictor.weights, name, model.*, radii), read as they were written and then mapped to
// ModelSources with a stated card. Defaults: what a config naming weights of its own got.
struct DeprecatedModelKeys {
  std::string name = "hivt";
  std::string version = "0";
  std::string weights;
  std::string osm_weights;
  std::string no_map_weights;
  bool trained = false;
  double map_radius_m = 100.0;
  double osm_map_radius_m = 0.0;  // 0: map_radius_m
  model::HivtOptions model;
};

// What the tables read into and print from: the configuration, the deprecated predictor keys
// beside it, and which key paths the file stated.
struct Draft {
  ServerConfig config;
  DeprecatedModelKeys deprecated;
  std::set<std::string> stated;
};

// A value as printed: one YAML scalar, or a mapping of names to scalars (regions, models); a
// scalar with line breaks is a mapping of its own, one key a line.
struct Printed {
  std::string scalar;
  std::optional<std::vector<std::pair<std::string, std::string>>> entries;
};

// One key of a section: either a value that reads and prints itself, or a section of keys.
struct Field {
  absl::string_view key;
  absl::string_view doc;  // meaning, unit and choices: the comment beside the key
  // A value: reads the key of `section` into the draft (absent: the default stays) and prints
  // it; absolute paths are printed relative to the directory given (none: as they are).
  std::function<absl::Status(const ConfigNode& section, Draft&)> read;
  std::function<Printed(const Draft&, const std::filesystem::path&)> print;
  // Bounds of the value, checked on every Validate; the message follows the key path.
  std::function<absl::Status(const Draft&)> check;
  // A section: its keys. A file that states the section replaces its defaults first when
  // `replace` is set (a list of models replaces the bundled ones whole).
  std::vector<Field> fields;
  std::function<void(Draft&)> replace;
  // Printed only when this holds (unset: always).
  std::function<bool(const Draft&)> shown;
};

Printed Scalar(std::string text) {
  Printed printed;
  printed.scalar = std::move(text);
  return printed;
}

Field Blank(absl::string_view key, absl::string_view doc) {
  Field field;
  field.key = key;
  field.doc = doc;
  return field;
}

std::string KeyPath(const std::string& parent, absl::string_view key) {
  return parent.empty() ? std::string(key) : absl::StrCat(parent, ".", key);
}

std::string Quoted(const std::string& text) {
  YAML::Emitter out;
  out << YAML::DoubleQuoted << text;
  return out.c_str();
}

// A word (a name, a device) as YAML writes it, quoted only where YAML needs it.
std::string Plain(const std::string& text) {
  YAML::Emitter out;
  out << text;
  return out.c_str();
}

std::string PrintedPath(const std::filesystem::path& path, const std::filesystem::path& base) {
  if (base.empty() || !path.is_absolute()) return Quoted(path.string());
  return Quoted(path.lexically_relative(base).string());
}

std::string Number(double value) { return absl::StrFormat("%g", value); }

absl::Status ReadPathValue(const ConfigNode& section, absl::string_view key,
                           std::filesystem::path* out) {
  std::string value = out->string();
  HIVT_RETURN_IF_ERROR(section.ReadPath(key, &value));
  *out = value;
  return absl::OkStatus();
}

// The bound a numeric key must keep, in the unit the file states it in.
struct Bound {
  double min;
  std::string message;
};
Bound AtLeast(int min) {
  return {static_cast<double>(min), absl::StrCat("must be at least ", min)};
}
Bound NotNegative(absl::string_view note = {}) {
  return {0.0, absl::StrCat("must not be negative", note)};
}

std::function<absl::Status(const Draft&)> CheckBound(std::function<double(const Draft&)> value,
                                                     std::optional<Bound> bound) {
  if (!bound) return nullptr;
  return [value = std::move(value), bound = *bound](const Draft& draft) {
    return value(draft) >= bound.min ? absl::OkStatus() : absl::InvalidArgumentError(bound.message);
  };
}

// Accessors are generic lambdas, `[](auto& d) -> auto& { return d.config.listen_address; }`:
// one expression gives the field to write when reading and to read when printing.

// int, double or bool, as written.
template <typename Access>
Field Value(absl::string_view key, Access access, absl::string_view doc,
            std::optional<Bound> bound = std::nullopt) {
  using T = std::decay_t<decltype(access(std::declval<Draft&>()))>;
  Field field = Blank(key, doc);
  field.read = [key, access](const ConfigNode& section, Draft& draft) {
    return section.Read(key, &access(draft));
  };
  field.print = [access](const Draft& draft, const std::filesystem::path&) {
    if constexpr (std::is_same_v<T, bool>) {
      return Scalar(access(draft) ? "true" : "false");
    } else if constexpr (std::is_same_v<T, double>) {
      return Scalar(Number(access(draft)));
    } else {
      return Scalar(absl::StrCat(access(draft)));
    }
  };
  field.check = CheckBound([access](const Draft& draft) { return double(access(draft)); }, bound);
  return field;
}

// An int64 hyper-parameter, written as an integer.
template <typename Access>
Field Int64(absl::string_view key, Access access, absl::string_view doc) {
  Field field = Blank(key, doc);
  field.read = [key, access](const ConfigNode& section, Draft& draft) {
    int value = static_cast<int>(access(draft));
    HIVT_RETURN_IF_ERROR(section.Read(key, &value));
    access(draft) = value;
    return absl::OkStatus();
  };
  field.print = [access](const Draft& draft, const std::filesystem::path&) {
    return Scalar(absl::StrCat(access(draft)));
  };
  return field;
}

// A string: quoted (addresses, names) or, for words like a log level or a device, plain.
enum class Quoting { kQuoted, kPlain };
template <typename Access>
Field Text(absl::string_view key, Access access, absl::string_view doc,
           Quoting quoting = Quoting::kQuoted,
           std::function<absl::Status(const std::string&)> check = {}) {
  Field field = Blank(key, doc);
  field.read = [key, access](const ConfigNode& section, Draft& draft) {
    return section.Read(key, &access(draft));
  };
  field.print = [access, quoting](const Draft& draft, const std::filesystem::path&) {
    return Scalar(quoting == Quoting::kQuoted ? Quoted(access(draft)) : Plain(access(draft)));
  };
  if (check) {
    field.check = [access, check = std::move(check)](const Draft& draft) {
      return check(access(draft));
    };
  }
  return field;
}

absl::Status NotEmpty(const std::string& text) {
  return text.empty() ? absl::InvalidArgumentError("empty") : absl::OkStatus();
}

// A file or directory, resolved against the config file's directory when relative.
template <typename Access>
Field Path(absl::string_view key, Access access, absl::string_view doc) {
  Field field = Blank(key, doc);
  field.read = [key, access](const ConfigNode& section, Draft& draft) {
    std::filesystem::path path = access(draft);
    HIVT_RETURN_IF_ERROR(ReadPathValue(section, key, &path));
    access(draft) = path.string();
    return absl::OkStatus();
  };
  field.print = [access](const Draft& draft, const std::filesystem::path& base) {
    return Scalar(PrintedPath(access(draft), base));
  };
  return field;
}

// An absl::Duration written as a number of `unit`s (seconds, milliseconds), kept to the
// microsecond.
template <typename Access>
Field Duration(absl::string_view key, Access access, absl::Duration unit, absl::string_view doc,
               std::optional<Bound> bound = std::nullopt) {
  Field field = Blank(key, doc);
  auto in_units = [access, unit](const Draft& draft) {
    return absl::FDivDuration(access(draft), unit);
  };
  field.read = [key, access, in_units, unit](const ConfigNode& section, Draft& draft) {
    double value = in_units(draft);
    HIVT_RETURN_IF_ERROR(section.Read(key, &value));
    access(draft) = absl::Microseconds(std::llround(value * absl::ToDoubleMicroseconds(unit)));
    return absl::OkStatus();
  };
  field.print = [in_units](const Draft& draft, const std::filesystem::path&) {
    return Scalar(Number(in_units(draft)));
  };
  field.check = CheckBound(in_units, bound);
  return field;
}

// A byte count written in MiB.
template <typename Access>
Field Mebibytes(absl::string_view key, Access access, absl::string_view doc,
                std::optional<Bound> bound = std::nullopt) {
  constexpr int64_t kMiB = int64_t{1} << 20;
  Field field = Blank(key, doc);
  auto in_mib = [access](const Draft& draft) { return static_cast<int>(access(draft) / kMiB); };
  field.read = [key, access, in_mib](const ConfigNode& section, Draft& draft) {
    int mib = in_mib(draft);
    HIVT_RETURN_IF_ERROR(section.Read(key, &mib));
    access(draft) = int64_t{mib} * kMiB;
    return absl::OkStatus();
  };
  field.print = [in_mib](const Draft& draft, const std::filesystem::path&) {
    return Scalar(absl::StrCat(in_mib(draft)));
  };
  field.check = CheckBound([in_mib](const Draft& draft) { return double(in_mib(draft)); }, bound);
  return field;
}

template <typename E>
struct Name {
  absl::string_view name;
  E value;
};

// An enumeration written by name. An empty string keeps the default, and a value without a name
// (TransportSecurity::kUnset) prints as the first name.
template <typename Access, typename E>
Field Names(absl::string_view key, Access access, std::vector<Name<E>> names,
            absl::string_view doc) {
  Field field = Blank(key, doc);
  field.read = [key, access, names](const ConfigNode& section, Draft& draft) {
    std::string text;
    HIVT_RETURN_IF_ERROR(section.Read(key, &text));
    if (text.empty()) return absl::OkStatus();
    for (const Name<E>& name : names) {
      if (name.name == text) {
        access(draft) = name.value;
        return absl::OkStatus();
      }
    }
    std::vector<absl::string_view> choices;
    choices.reserve(names.size());
    for (const Name<E>& name : names) choices.push_back(name.name);
    const absl::string_view last = choices.back();
    choices.pop_back();
    return absl::InvalidArgumentError(absl::StrCat(KeyPath(section.path(), key), ": expected ",
                                                   absl::StrJoin(choices, ", "), " or ", last,
                                                   ", got '", text, "'"));
  };
  field.print = [access, names](const Draft& draft, const std::filesystem::path&) {
    for (const Name<E>& name : names) {
      if (name.value == access(draft)) return Scalar(std::string(name.name));
    }
    return Scalar(std::string(names.front().name));
  };
  return field;
}

Field Section(absl::string_view key, absl::string_view doc, std::vector<Field> fields) {
  Field field = Blank(key, doc);
  field.fields = std::move(fields);
  return field;
}

// One region of maps.osm.regions: `name: FILE`, or `name: {file: FILE, frame: {utm_zone,
// origin_lat, origin_lon}}` for a region outside the AV2 cities.
absl::StatusOr<map::RegionConfig> ReadRegion(const ConfigNode& regions, const std::string& name) {
  map::RegionConfig region;
  region.name = name;
  if (!regions.HasMapping(name)) {
    HIVT_RETURN_IF_ERROR(ReadPathValue(regions, name, &region.osm_path));
    return region;
  }
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> entry, regions.Child(name));
  HIVT_RETURN_IF_ERROR(entry->CheckKeys({"file", "frame"}));
  HIVT_RETURN_IF_ERROR(ReadPathValue(*entry, "file", &region.osm_path));
  const std::string path = absl::StrCat("maps.osm.regions.", name);
  if (region.osm_path.empty()) return absl::InvalidArgumentError(path + ".file: required");
  HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> frame, entry->Child("frame"));
  if (!frame) return region;  // AV2 codes have their frame; others are refused by Validate
  HIVT_RETURN_IF_ERROR(frame->CheckKeys({"utm_zone", "origin_lat", "origin_lon"}));
  int utm_zone = 0;
  double lat = std::nan("");
  double lon = std::nan("");
  HIVT_RETURN_IF_ERROR(frame->Read("utm_zone", &utm_zone));
  HIVT_RETURN_IF_ERROR(frame->Read("origin_lat", &lat));
  HIVT_RETURN_IF_ERROR(frame->Read("origin_lon", &lon));
  if (!(std::abs(lat) <= 90.0) || !(std::abs(lon) <= 180.0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ".frame: origin_lat (-90 to 90) and origin_lon (-180 to 180) are required, degrees"));
  }
  absl::StatusOr<geo::CityFrameParams> params =
      geo::UtmFrameAt(geo::LonLat{lon, lat}, utm_zone, name);
  if (!params.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ".frame: ", params.status().message()));
  }
  region.frame = *std::move(params);
  return region;
}

std::string PrintedRegion(const map::RegionConfig& region, const std::filesystem::path& base) {
  if (!region.frame || geo::FindAv2CityFrame(region.name).ok()) {
    return PrintedPath(region.osm_path, base);
  }
  return absl::StrFormat("file: %s\nframe: {utm_zone: %d, origin_lat: %.15g, origin_lon: %.15g}",
                         PrintedPath(region.osm_path, base), region.frame->utm_zone,
                         region.frame->origin_lat_deg, region.frame->origin_lon_deg);
}

// maps.osm.regions: region name -> file (and frame). A listed mapping replaces the bundled
// regions.
Field Regions(absl::string_view doc) {
  Field field = Blank("regions", doc);
  field.read = [](const ConfigNode& osm, Draft& draft) -> absl::Status {
    HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> regions, osm.Child("regions"));
    if (!regions) return absl::OkStatus();
    std::vector<map::RegionConfig>& listed = draft.config.maps.osm.regions;
    listed.clear();
    for (const std::string& name : regions->Keys()) {
      HIVT_ASSIGN_OR_RETURN(map::RegionConfig region, ReadRegion(*regions, name));
      listed.push_back(std::move(region));
    }
    return absl::OkStatus();
  };
  field.print = [](const Draft& draft, const std::filesystem::path& base) {
    Printed printed;
    printed.entries.emplace();
    for (const map::RegionConfig& region : draft.config.maps.osm.regions) {
      printed.entries->emplace_back(region.name, PrintedRegion(region, base));
    }
    return printed;
  };
  return field;
}

// maps.lanelet2.maps: name -> {file, region}. None by default.
Field Lanelet2Maps(absl::string_view doc) {
  Field field = Blank("maps", doc);
  field.read = [](const ConfigNode& lanelet2, Draft& draft) -> absl::Status {
    HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> maps, lanelet2.Child("maps"));
    if (!maps) return absl::OkStatus();
    std::vector<Lanelet2Config::Preloaded>& listed = draft.config.maps.lanelet2.maps;
    listed.clear();
    for (const std::string& name : maps->Keys()) {
      const std::string path = absl::StrCat("maps.lanelet2.maps.", name);
      if (!maps->HasMapping(name)) {
        return absl::InvalidArgumentError(path + ": expected {file: FILE, region: REGION}");
      }
      HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> entry, maps->Child(name));
      HIVT_RETURN_IF_ERROR(entry->CheckKeys({"file", "region"}));
      Lanelet2Config::Preloaded map;
      map.name = name;
      HIVT_RETURN_IF_ERROR(ReadPathValue(*entry, "file", &map.file));
      HIVT_RETURN_IF_ERROR(entry->Read("region", &map.region));
      if (map.file.empty()) return absl::InvalidArgumentError(path + ".file: required");
      if (map.region.empty()) {
        return absl::InvalidArgumentError(
            path +
            ".region: required (a region of maps.osm.regions or an AV2 code: the map is "
            "built in its frame)");
      }
      listed.push_back(std::move(map));
    }
    return absl::OkStatus();
  };
  field.print = [](const Draft& draft, const std::filesystem::path& base) {
    Printed printed;
    printed.entries.emplace();
    for (const Lanelet2Config::Preloaded& map : draft.config.maps.lanelet2.maps) {
      printed.entries->emplace_back(
          map.name,
          absl::StrFormat("file: %s\nregion: %s", PrintedPath(map.file, base), map.region));
    }
    return printed;
  };
  field.check = [](const Draft& draft) -> absl::Status {
    for (const Lanelet2Config::Preloaded& map : draft.config.maps.lanelet2.maps) {
      HIVT_RETURN_IF_ERROR(map::ValidateRegionName(map.name, map.name));
      if (geo::FindAv2CityFrame(map.name).ok()) {
        return absl::InvalidArgumentError(
            absl::StrCat(map.name, ": an AV2 code names an OSM region; give the map a name"));
      }
      const std::vector<map::RegionConfig>& regions = draft.config.maps.osm.regions;
      const bool known =
          geo::FindAv2CityFrame(map.region).ok() ||
          std::any_of(regions.begin(), regions.end(),
                      [&](const map::RegionConfig& region) { return region.name == map.region; });
      if (!known) {
        return absl::InvalidArgumentError(
            absl::StrCat(map.name, ".region: \"", map.region,
                         "\" is neither a region of maps.osm.regions nor an AV2 code"));
      }
    }
    return absl::OkStatus();
  };
  return field;
}

// predictor.models.osm and .none: a model directory, or none (the hd model serves).
template <typename Access>
Field OptionalModel(absl::string_view key, Access access, absl::string_view doc) {
  Field field = Blank(key, doc);
  field.read = [key, access](const ConfigNode& models, Draft& draft) {
    std::filesystem::path dir;
    HIVT_RETURN_IF_ERROR(ReadPathValue(models, key, &dir));
    if (!dir.empty()) access(draft).emplace().dir = dir;
    return absl::OkStatus();
  };
  field.print = [access](const Draft& draft, const std::filesystem::path& base) {
    return Scalar(PrintedPath(access(draft)->dir, base));
  };
  field.shown = [access](const Draft& draft) { return access(draft).has_value(); };
  return field;
}

bool StatesModelInConfig(const Draft& draft) {
  return draft.config.predictor.hivt.hd.stated_card.has_value();
}

std::vector<Field> ServerFields() {
  return {
      Text(
          "listen", [](auto& d) -> auto& { return d.config.listen_address; },
          "gRPC HOST:PORT; port 0 picks a free port (logged)", Quoting::kQuoted, NotEmpty),
      Text(
          "metrics_listen", [](auto& d) -> auto& { return d.config.metrics_listen_address; },
          "Prometheus /metrics HOST:PORT; port 0 picks a free port", Quoting::kQuoted, NotEmpty),
      Duration(
          "drain_timeout_s", [](auto& d) -> auto& { return d.config.drain_timeout; },
          absl::Seconds(1), "on SIGTERM/SIGINT: finish in-flight work for this long",
          NotNegative()),
      Value(
          "max_message_bytes", [](auto& d) -> auto& { return d.config.max_message_bytes; },
          "request and response size limit (inline maps are MBs)", AtLeast(1024)),
      Value(
          "max_concurrent_streams",
          [](auto& d) -> auto& { return d.config.max_concurrent_streams; },
          "HTTP/2 streams per connection; more wait in the client", AtLeast(1)),
      Text(
          "log_level", [](auto& d) -> auto& { return d.config.log_level; },
          "trace, debug, info, warn, error", Quoting::kPlain),
      Section(
          "tls", "",
          {
              Names(
                  "mode", [](auto& d) -> auto& { return d.config.tls.mode; },
                  std::vector<Name<service::TransportSecurity>>{
                      {"plaintext", service::TransportSecurity::kPlaintext},
                      {"tls", service::TransportSecurity::kTls},
                      {"mtls", service::TransportSecurity::kMutualTls}},
                  "plaintext, tls or mtls (clients need a certificate signed by "
                  "client_ca_file). Left out, the port is plaintext and must listen on a "
                  "loopback address: never exposed by omission."),
              Path(
                  "cert_file", [](auto& d) -> auto& { return d.config.tls.cert_file; },
                  "tls, mtls: PEM certificate chain of the server"),
              Path(
                  "key_file", [](auto& d) -> auto& { return d.config.tls.key_file; },
                  "tls, mtls: its PEM private key"),
              Path(
                  "client_ca_file", [](auto& d) -> auto& { return d.config.tls.client_ca_file; },
                  "mtls: PEM CAs the client certificates must chain to"),
          }),
  };
}

std::vector<Field> LimitsFields() {
  return {
      Value(
          "max_scenes_per_request",
          [](auto& d) -> auto& { return d.config.limits.max_scenes_per_request; },
          "more gives INVALID_ARGUMENT naming the limit"),
      Value(
          "max_agents_per_scene",
          [](auto& d) -> auto& { return d.config.limits.max_agents_per_scene; },
          "more gives INVALID_ARGUMENT naming the limit"),
      // Checked by the predictor that enforces it (HivtPredictorOptions::Validate).
      Value(
          "max_lane_segments_per_scene",
          [](auto& d) -> auto& { return d.config.predictor.hivt.max_lane_segments_per_scene; },
          "lane segments in the receptive field; more: INVALID_ARGUMENT"),
  };
}

std::vector<Field> BatchingFields() {
  return {
      Value(
          "max_batch_scenes", [](auto& d) -> auto& { return d.config.batching.max_batch_scenes; },
          "scenes per forward pass; 1 turns batching off"),
      Value(
          "max_batch_agents", [](auto& d) -> auto& { return d.config.batching.max_batch_agents; },
          "agents (model nodes) per forward; a larger scene runs alone"),
      Value(
          "max_batch_lane_segments",
          [](auto& d) -> auto& { return d.config.batching.max_batch_lane_segments; },
          "lane segments (map vectors) per forward"),
      Duration(
          "max_batch_delay_ms", [](auto& d) -> auto& { return d.config.batching.max_batch_delay; },
          absl::Milliseconds(1), "how long the oldest queued scene waits for company"),
      Duration(
          "fairness_window_ms", [](auto& d) -> auto& { return d.config.batching.fairness_window; },
          absl::Milliseconds(1), "EDF, but served as if due at most this long after queueing"),
      Value(
          "max_queued_scenes", [](auto& d) -> auto& { return d.config.batching.max_queued_scenes; },
          "admitted, unanswered scenes; beyond: RESOURCE_EXHAUSTED"),
      Value(
          "max_queued_agents", [](auto& d) -> auto& { return d.config.batching.max_queued_agents; },
          "the same bound in agents (memory); retry-after-ms trailer"),
      Mebibytes(
          "max_queued_mb", [](auto& d) -> auto& { return d.config.batching.max_queued_bytes; },
          "the same bound in MiB of queued input (inline maps included)"),
      Value(
          "workers", [](auto& d) -> auto& { return d.config.batching.workers; },
          "batches running at once per model and device"),
      Value(
          "prepare_threads", [](auto& d) -> auto& { return d.config.runtime.prepare_threads; },
          "CPU threads for map lookup and features (Prepare)", AtLeast(1)),
      Value(
          "intra_op_threads", [](auto& d) -> auto& { return d.config.runtime.intra_op_threads; },
          "libtorch threads per worker; 0: cores / workers", NotNegative()),
  };
}

std::vector<Field> DeprecatedModelFields() {
  auto shown = [](Field field) {
    field.shown = StatesModelInConfig;
    return field;
  };
  return {
      shown(Text(
          "name", [](auto& d) -> auto& { return d.deprecated.name; },
          "deprecated (card.json): the name responses report")),
      shown(Text(
          "version", [](auto& d) -> auto& { return d.deprecated.version; },
          "deprecated (card.json)")),
      shown(Path(
          "weights", [](auto& d) -> auto& { return d.deprecated.weights; },
          "deprecated (predictor.models.hd): official state_dict")),
      shown(Path(
          "osm_weights", [](auto& d) -> auto& { return d.deprecated.osm_weights; },
          "deprecated (predictor.models.osm): for OSM-map scenes")),
      shown(Path(
          "no_map_weights", [](auto& d) -> auto& { return d.deprecated.no_map_weights; },
          "deprecated (predictor.models.none): for scenes without a map")),
      shown(Value(
          "trained", [](auto& d) -> auto& { return d.deprecated.trained; },
          "deprecated (card.json): false says model_trained=false")),
      shown(Value(
          "map_radius_m", [](auto& d) -> auto& { return d.deprecated.map_radius_m; },
          "deprecated (card.json model.map_radius): receptive field")),
      shown(Value(
          "osm_map_radius_m", [](auto& d) -> auto& { return d.deprecated.osm_map_radius_m; },
          "deprecated (osm card.json): OSM-map radius; 0: map_radius_m")),
      shown(Section(
          "model", "deprecated (card.json model): the weights' architecture",
          {
              Int64(
                  "embed_dim", [](auto& d) -> auto& { return d.deprecated.model.embed_dim; },
                  "64 (HiVT-64) or 128 (HiVT-128)"),
              Int64(
                  "historical_steps",
                  [](auto& d) -> auto& { return d.deprecated.model.historical_steps; }, ""),
              Int64(
                  "future_steps", [](auto& d) -> auto& { return d.deprecated.model.future_steps; },
                  ""),
              Int64(
                  "num_modes", [](auto& d) -> auto& { return d.deprecated.model.num_modes; }, ""),
              Int64(
                  "num_heads", [](auto& d) -> auto& { return d.deprecated.model.num_heads; }, ""),
              Int64(
                  "num_temporal_layers",
                  [](auto& d) -> auto& { return d.deprecated.model.num_temporal_layers; }, ""),
              Int64(
                  "num_global_layers",
                  [](auto& d) -> auto& { return d.deprecated.model.num_global_layers; }, ""),
              Value(
                  "local_radius", [](auto& d) -> auto& { return d.deprecated.model.local_radius; },
                  "agent-agent interaction radius per time step"),
              Value(
                  "parallel", [](auto& d) -> auto& { return d.deprecated.model.parallel; },
                  "all history steps in one pass (same results as per step)"),
              Value(
                  "class_input", [](auto& d) -> auto& { return d.deprecated.model.class_input; },
                  "AV2 class embedding (weights must have type_embed)"),
          })),
  };
}

// predictor.models: a file that lists models replaces the bundled ones whole.
Field ModelsSection() {
  Field hd = Path(
      "hd", [](auto& d) -> auto& { return d.config.predictor.hivt.hd.dir; },
      "HD map lanes; required for kind hivt");
  hd.check = [](const Draft& draft) {
    const PredictorConfig& predictor = draft.config.predictor;
    const bool named = !predictor.hivt.hd.dir.empty() || predictor.hivt.hd.stated_card;
    return predictor.kind != "hivt" || named
               ? absl::OkStatus()
               : absl::InvalidArgumentError("required for kind hivt (a model directory)");
  };
  Field models = Section(
      "models",
      "model directories (card.json + weights.pt, docs/model-card.md) per map source a scene "
      "ends up with; osm, none or lanelet2 left out: the hd model serves those scenes",
      {
          std::move(hd),
          OptionalModel(
              "osm", [](auto& d) -> auto& { return d.config.predictor.hivt.osm; },
              "OpenStreetMap lanes"),
          OptionalModel(
              "none", [](auto& d) -> auto& { return d.config.predictor.hivt.none; }, "no map"),
          OptionalModel(
              "lanelet2", [](auto& d) -> auto& { return d.config.predictor.hivt.lanelet2; },
              "Lanelet2 lanes (HD-like: the hd model serves them unless named)"),
      });
  models.replace = [](Draft& draft) {
    serving::HivtPredictorOptions& hivt = draft.config.predictor.hivt;
    hivt.hd = {};
    hivt.osm.reset();
    hivt.none.reset();
    hivt.lanelet2.reset();
  };
  models.shown = [](const Draft& draft) { return !StatesModelInConfig(draft); };
  return models;
}

std::vector<Field> PredictorFields() {
  std::vector<Field> fields = {
      Text(
          "kind", [](auto& d) -> auto& { return d.config.predictor.kind; },
          "hivt, or constant_velocity (map-free baseline; --predictor)", Quoting::kPlain,
          [](const std::string& kind) {
            return kind == "hivt" || kind == "constant_velocity"
                       ? absl::OkStatus()
                       : absl::InvalidArgumentError(
                             absl::StrCat("unknown kind '", kind, "' (constant_velocity or hivt)"));
          }),
      ModelsSection(),
      Text(
          "device", [](auto& d) -> auto& { return d.config.predictor.hivt.device; },
          "cpu, cuda or cuda:N (CUDA needs a CUDA libtorch)", Quoting::kPlain),
      Names(
          "on_missing_map",
          [](auto& d) -> auto& { return d.config.predictor.map_policy.on_missing_map; },
          std::vector<Name<serving::MissingMapPolicy>>{
              {"fallback", serving::MissingMapPolicy::kFallback},
              {"fail", serving::MissingMapPolicy::kFailedPrecondition}},
          "fallback: next rung (HD, Lanelet2, OSM, none), flagged; fail: FAILED_PRECONDITION"),
      Names(
          "on_model_failure",
          [](auto& d) -> auto& { return d.config.predictor.hivt.on_model_failure; },
          std::vector<Name<serving::OnModelFailure>>{
              {"constant_velocity", serving::OnModelFailure::kConstantVelocity},
              {"fail", serving::OnModelFailure::kFail}},
          "failed forward: constant_velocity (flagged) or fail (INTERNAL)"),
  };
  for (Field& field : DeprecatedModelFields()) fields.push_back(std::move(field));
  return fields;
}

std::vector<Field> MapsFields() {
  return {
      Path(
          "hd_map_dir", [](auto& d) -> auto& { return d.config.maps.hd_map_dir; },
          "preload every log_map_archive_*.json here (by log id)"),
      Value(
          "hd_memory_budget_mb", [](auto& d) -> auto& { return d.config.maps.hd_memory_budget_mb; },
          "parsed HD maps, inline ones with their JSON; inline maps LRU-evicted beyond",
          AtLeast(1)),
      Section("osm", "OpenStreetMap regions for map source OSM (and AUTO)",
              {
                  Regions("region -> file (.osm, .osm.bz2, .osm.pbf), or {file, frame: {utm_zone, "
                          "origin_lat, origin_lon}} outside the AV2 cities; the defaults are the "
                          "bundled extracts of data/osm; a mapping replaces them, {} serves none"),
                  Mebibytes(
                      "memory_budget_mb",
                      [](auto& d) -> auto& { return d.config.maps.osm.memory_budget_bytes; },
                      "loaded regions; least recently used evicted beyond", AtLeast(1)),
                  Value(
                      "preload", [](auto& d) -> auto& { return d.config.maps.osm.preload; },
                      "true: load every region at start (in the background)"),
                  Value(
                      "reload_on_change",
                      [](auto& d) -> auto& { return d.config.maps.osm.reload_on_change; },
                      "a changed file is reloaded; requests keep their version"),
                  Value(
                      "max_waiters", [](auto& d) -> auto& { return d.config.maps.osm.max_waiters; },
                      "prepare threads that may wait for a load; others: \"loading\"",
                      NotNegative(" (0: never wait)")),
                  Names(
                      "while_loading", [](auto& d) -> auto& {
                        return d.config.predictor.map_policy.while_osm_loading;
                      },
                      std::vector<Name<serving::WhileOsmLoading>>{
                          {"wait", serving::WhileOsmLoading::kWait},
                          {"unavailable", serving::WhileOsmLoading::kUnavailable},
                          {"fallback", serving::WhileOsmLoading::kFallback}},
                      "wait (until the request's deadline), unavailable, fallback"),
              }),
      Section("lanelet2", "Lanelet2 maps (map source LANELET2 and AUTO), inline and preloaded",
              {
                  Lanelet2Maps("preloaded maps: name -> {file: FILE.osm, region: REGION}, built "
                               "in that OSM region's (or AV2 city's) frame; none by default"),
                  Text(
                      "lane_subtypes",
                      [](auto& d) -> auto& { return d.config.maps.lanelet2.lane_subtypes; },
                      "comma-separated lanelet subtypes that become lanes; others are dropped",
                      Quoting::kPlain,
                      [](const std::string& subtypes) {
                        return subtypes.empty() ? absl::InvalidArgumentError(
                                                      "name at least one subtype (road, ...)")
                                                : absl::OkStatus();
                      }),
                  Value(
                      "max_piece_length_m",
                      [](auto& d) -> auto& { return d.config.maps.lanelet2.max_piece_length_m; },
                      "a longer lanelet is cut into pieces no longer, as AV2 lane segments are",
                      AtLeast(1)),
                  Value(
                      "reload_on_change",
                      [](auto& d) -> auto& { return d.config.maps.lanelet2.reload_on_change; },
                      "a changed preloaded file is reloaded; requests keep their version"),
              }),
  };
}

std::vector<Field> SessionFields() {
  return {
      Value(
          "max_sessions", [](auto& d) -> auto& { return d.config.sessions.max_sessions; },
          "open StreamForecasts sessions; more: RESOURCE_EXHAUSTED", AtLeast(1)),
      Value(
          "max_tracks", [](auto& d) -> auto& { return d.config.sessions.max_tracks; },
          "live tracks per session; a frame that would pass it is refused", AtLeast(1)),
      Value(
          "max_replay_frames", [](auto& d) -> auto& { return d.config.sessions.max_replay_frames; },
          "frames an open may replay after a reconnect", NotNegative()),
      Value(
          "max_session_mb", [](auto& d) -> auto& { return d.config.sessions.max_session_mb; },
          "a session's map, histories and modes; more ends it", AtLeast(1)),
      Duration(
          "frame_deadline_ms", [](auto& d) -> auto& { return d.config.sessions.frame_deadline; },
          absl::Milliseconds(1), "a frame's answer is due this long after its receipt"),
      Duration(
          "idle_timeout_s", [](auto& d) -> auto& { return d.config.sessions.idle_timeout; },
          absl::Seconds(1), "a session without a frame for this long ends UNAVAILABLE"),
      Duration(
          "track_timeout_ms", [](auto& d) -> auto& { return d.config.sessions.track_timeout; },
          absl::Milliseconds(1), "a track not seen for this long ends"),
      Duration(
          "max_interpolation_gap_ms",
          [](auto& d) -> auto& { return d.config.sessions.max_interpolation_gap; },
          absl::Milliseconds(1), "longer gaps between observations leave invalid steps"),
      Value(
          "max_speed_mps", [](auto& d) -> auto& { return d.config.sessions.max_speed_mps; },
          "a track moving faster restarts its history (trackers reuse ids)"),
      Value(
          "mode_match_threshold_m",
          [](auto& d) -> auto& { return d.config.sessions.mode_match_threshold_m; },
          "mean distance within which a mode keeps its id from the previous frame"),
  };
}

// Every key of the file, section by section.
const std::vector<Field>& ConfigTable() {
  static const std::vector<Field>* const kTable = new std::vector<Field>{
      Section("server", "", ServerFields()),
      Section("limits",
              "The answer must fit server.max_message_bytes: a forecast agent costs 6 modes x 60 "
              "points x 38 B = 13.7 kB, the largest bundled scene (94 agents, all 79 forecastable "
              "forecast) answers 1.09 MB, and 16 MiB / 1.09 MB = 15.4. Larger answers are refused "
              "up front with their size.",
              LimitsFields()),
      Section("batching", "one dynamic batcher per model and device", BatchingFields()),
      Section("predictor", "", PredictorFields()),
      Section("maps", "", MapsFields()),
      Section("sessions", "planner sessions (StreamForecasts, docs/api.md section 5)",
              SessionFields()),
  };
  return *kTable;
}

absl::Status ReadFields(const ConfigNode& section, const std::vector<Field>& fields, Draft& draft) {
  const std::vector<std::string> keys = section.Keys();
  for (const std::string& key : keys) {
    const bool known = std::any_of(fields.begin(), fields.end(),
                                   [&](const Field& field) { return field.key == key; });
    if (!known) {
      return absl::InvalidArgumentError(
          absl::StrCat(KeyPath(section.path(), key), ": unknown key"));
    }
    draft.stated.insert(KeyPath(section.path(), key));
  }
  for (const Field& field : fields) {
    if (field.read) {
      HIVT_RETURN_IF_ERROR(field.read(section, draft));
      continue;
    }
    HIVT_ASSIGN_OR_RETURN(std::optional<ConfigNode> child, section.Child(field.key));
    if (!child) continue;
    if (field.replace) field.replace(draft);
    HIVT_RETURN_IF_ERROR(ReadFields(*child, field.fields, draft));
  }
  return absl::OkStatus();
}

absl::Status CheckFields(const std::vector<Field>& fields, const Draft& draft,
                         const std::string& parent) {
  for (const Field& field : fields) {
    const std::string path = KeyPath(parent, field.key);
    HIVT_RETURN_IF_ERROR(CheckFields(field.fields, draft, path));
    if (!field.check) continue;
    if (absl::Status status = field.check(draft); !status.ok()) {
      return absl::Status(status.code(), absl::StrCat(path, ": ", status.message()));
    }
  }
  return absl::OkStatus();
}

// Where a key's comment starts when it fits beside the key, as in deploy/server.yaml.
constexpr size_t kCommentColumn = 37;
constexpr size_t kLineWidth = 100;

void AppendComment(absl::string_view text, size_t indent, std::string& out) {
  const std::string prefix = absl::StrCat(std::string(indent, ' '), "#");
  std::string line = prefix;
  for (absl::string_view word : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
    if (line.size() > prefix.size() && line.size() + 1 + word.size() > kLineWidth) {
      absl::StrAppend(&out, line, "\n");
      line = prefix;
    }
    absl::StrAppend(&line, " ", word);
  }
  absl::StrAppend(&out, line, "\n");
}

// `body` at `indent` with `doc` beside it, or, when that would pass the line width, on comment
// lines above it (a key) or below it at `below_indent` (a section: the comment opens it).
void AppendLine(absl::string_view body, absl::string_view doc, size_t indent,
                std::optional<size_t> below_indent, std::string& out) {
  std::string line = absl::StrCat(std::string(indent, ' '), body);
  if (!doc.empty()) {
    const size_t pad = line.size() < kCommentColumn ? kCommentColumn - line.size() : 1;
    const std::string beside = absl::StrCat(line, std::string(pad, ' '), "# ", doc);
    if (beside.size() <= kLineWidth) {
      absl::StrAppend(&out, beside, "\n");
      return;
    }
    if (!below_indent) AppendComment(doc, indent, out);
  }
  absl::StrAppend(&out, line, "\n");
  if (!doc.empty() && below_indent) AppendComment(doc, *below_indent, out);
}

void PrintFields(const std::vector<Field>& fields, const Draft& draft,
                 const std::filesystem::path& base, size_t indent, std::string& out) {
  for (const Field& field : fields) {
    if (field.shown && !field.shown(draft)) continue;
    if (!field.print) {
      AppendLine(absl::StrCat(field.key, ":"), field.doc, indent, indent + 2, out);
      PrintFields(field.fields, draft, base, indent + 2, out);
      continue;
    }
    const Printed printed = field.print(draft, base);
    if (!printed.entries) {
      AppendLine(absl::StrCat(field.key, ": ", printed.scalar), field.doc, indent, std::nullopt,
                 out);
      continue;
    }
    if (printed.entries->empty()) {
      AppendLine(absl::StrCat(field.key, ": {}"), field.doc, indent, std::nullopt, out);
      continue;
    }
    AppendLine(absl::StrCat(field.key, ":"), field.doc, indent, std::nullopt, out);
    for (const auto& [name, value] : *printed.entries) {
      if (value.find('\n') == std::string::npos) {
        AppendLine(absl::StrCat(name, ": ", value), "", indent + 2, std::nullopt, out);
        continue;
      }
      // A mapping of its own, one key a line.
      AppendLine(absl::StrCat(name, ":"), "", indent + 2, std::nullopt, out);
      for (absl::string_view line : absl::StrSplit(value, '\n')) {
        AppendLine(std::string(line), "", indent + 4, std::nullopt, out);
      }
    }
  }
}

// The deprecated keys of a model described in the config, as the draft reads them: each with
// what replaces it.
struct DeprecatedKey {
  absl::string_view key;
  absl::string_view replacement;
};
constexpr DeprecatedKey kDeprecatedModelKeys[] = {
    {"name", "the name in the card.json of the model directory named by predictor.models.hd"},
    {"version", "the version in the card.json of the model directory named by predictor.models.hd"},
    {"weights",
     "a model directory (card.json + weights.pt, docs/model-card.md) named by "
     "predictor.models.hd"},
    {"osm_weights", "a model directory named by predictor.models.osm"},
    {"no_map_weights", "a model directory named by predictor.models.none"},
    {"trained",
     "the trained flag in the card.json of the model directory named by predictor.models.hd"},
    {"map_radius_m",
     "model.map_radius in the card.json of the model directory named by predictor.models.hd"},
    {"osm_map_radius_m",
     "model.map_radius in the card.json of the model directory named by predictor.models.osm"},
    {"model",
     "model (the hyper-parameters) in the card.json of the model directory named by "
     "predictor.models.hd"},
};

serving::ModelSource StatedModel(const DeprecatedModelKeys& keys, const std::string& weights,
                                 const char* map_source, double map_radius) {
  model::ModelCard card;
  card.name = keys.name;
  card.version = keys.version;
  card.trained = keys.trained;
  card.model = keys.model;
  card.model.map_radius =
      map_radius;  // one radius for lane selection and pairs (docs/spec/preprocessing.md 7.5)
  card.map_source = map_source;
  serving::ModelSource source;
  source.stated_card = std::move(card);
  source.stated_weights = weights;
  return source;
}

// Maps the deprecated predictor keys the file stated to their replacements, one deprecation per
// key. Weights of the config's own replace the bundled models whole (the keys left out take the
// plain defaults, as they always did); without weights the keys no longer describe anything.
absl::Status MapDeprecatedKeys(Draft& draft) {
  ServerConfig& config = draft.config;
  const DeprecatedModelKeys& keys = draft.deprecated;
  auto stated = [&](absl::string_view key) {
    return draft.stated.count(absl::StrCat("predictor.", key)) > 0;
  };
  if (!keys.weights.empty()) {
    if (stated("models")) {
      return absl::InvalidArgumentError(
          "predictor.weights: deprecated, and predictor.models names the models too: state "
          "predictor.models only");
    }
    serving::HivtPredictorOptions& hivt = config.predictor.hivt;
    hivt.hd = StatedModel(keys, keys.weights, "hd", keys.map_radius_m);
    const double osm_radius =
        keys.osm_map_radius_m > 0.0 ? keys.osm_map_radius_m : keys.map_radius_m;
    hivt.osm.reset();
    // The HD weights serve OSM scenes at a radius of their own when one is stated.
    if (!keys.osm_weights.empty() || osm_radius != keys.map_radius_m) {
      hivt.osm = StatedModel(keys, keys.osm_weights.empty() ? keys.weights : keys.osm_weights,
                             "osm", osm_radius);
    }
    hivt.none.reset();
    if (!keys.no_map_weights.empty()) {
      hivt.none = StatedModel(keys, keys.no_map_weights, "none", keys.map_radius_m);
    }
  }
  for (const DeprecatedKey& deprecated : kDeprecatedModelKeys) {
    if (!stated(deprecated.key)) continue;
    if (!keys.weights.empty()) {
      config.deprecations.push_back(
          absl::StrCat("predictor.", deprecated.key, ": deprecated; use ", deprecated.replacement));
    } else if (deprecated.key == "weights") {
      config.deprecations.push_back(
          "predictor.weights: deprecated and ignored (empty): predictor.models names the model "
          "directories");
    } else {
      config.deprecations.push_back(absl::StrCat(
          "predictor.", deprecated.key,
          ": deprecated and ignored without predictor.weights: the card.json of each model "
          "directory named by predictor.models describes its model"));
    }
  }
  // on_missing_map: fail used to make a failed forward fail the batch too.
  if (config.predictor.map_policy.on_missing_map ==
          serving::MissingMapPolicy::kFailedPrecondition &&
      !stated("on_model_failure")) {
    config.predictor.hivt.on_model_failure = serving::OnModelFailure::kFail;
    config.deprecations.push_back(
        "predictor.on_missing_map: fail no longer decides what a failed model forward gives: "
        "state predictor.on_model_failure: fail (taken as stated for now)");
  }
  return absl::OkStatus();
}

// The draft that prints `config`: a model the config describes goes back to the deprecated keys
// that describe it (there are no others).
Draft DraftOf(const ServerConfig& config) {
  Draft draft;
  draft.config = config;
  const serving::HivtPredictorOptions& hivt = config.predictor.hivt;
  if (!hivt.hd.stated_card) return draft;
  DeprecatedModelKeys& keys = draft.deprecated;
  const model::ModelCard& card = *hivt.hd.stated_card;
  keys.name = card.name;
  keys.version = card.version;
  keys.trained = card.trained;
  keys.model = card.model;
  keys.map_radius_m = card.model.map_radius;
  keys.weights = hivt.hd.stated_weights.string();
  if (hivt.osm && hivt.osm->stated_card) {
    keys.osm_map_radius_m = hivt.osm->stated_card->model.map_radius;
    if (hivt.osm->stated_weights != hivt.hd.stated_weights) {
      keys.osm_weights = hivt.osm->stated_weights.string();
    }
  }
  if (hivt.none && hivt.none->stated_card) keys.no_map_weights = hivt.none->stated_weights.string();
  return draft;
}

absl::StatusOr<ServerConfig> FromRoot(const ConfigNode& root) {
  Draft draft;
  HIVT_RETURN_IF_ERROR(ReadFields(root, ConfigTable(), draft));
  HIVT_RETURN_IF_ERROR(MapDeprecatedKeys(draft));
  HIVT_RETURN_IF_ERROR(draft.config.Validate());
  return std::move(draft.config);
}

// "127.0.0.1:50051", "localhost:0", "[::1]:50051".
bool IsLoopbackAddress(absl::string_view address) {
  const std::string host = SplitHostPort(address).host;
  return host == "localhost" || host == "[::1]" || absl::StartsWith(host, "127.");
}

absl::Status ValidateTls(const service::TlsConfig& tls, const std::string& listen_address) {
  using service::TransportSecurity;
  switch (tls.mode) {
    case TransportSecurity::kUnset:
      if (!IsLoopbackAddress(listen_address)) {
        return absl::InvalidArgumentError(absl::StrCat(
            "server.tls.mode: not set, and server.listen (", listen_address,
            ") is not a loopback address; set tls or mtls, or plaintext to serve unencrypted "
            "on purpose"));
      }
      [[fallthrough]];
    case TransportSecurity::kPlaintext:
      if (!tls.cert_file.empty() || !tls.key_file.empty() || !tls.client_ca_file.empty()) {
        return absl::InvalidArgumentError(
            "server.tls: certificate files given but mode is not tls or mtls");
      }
      return absl::OkStatus();
    case TransportSecurity::kTls:
    case TransportSecurity::kMutualTls:
      break;
  }
  if (tls.cert_file.empty()) {
    return absl::InvalidArgumentError("server.tls.cert_file: required for mode tls and mtls");
  }
  if (tls.key_file.empty()) {
    return absl::InvalidArgumentError("server.tls.key_file: required for mode tls and mtls");
  }
  if (tls.mode == TransportSecurity::kMutualTls && tls.client_ca_file.empty()) {
    return absl::InvalidArgumentError("server.tls.client_ca_file: required for mode mtls");
  }
  if (tls.mode == TransportSecurity::kTls && !tls.client_ca_file.empty()) {
    return absl::InvalidArgumentError(
        "server.tls.client_ca_file: only used with mode mtls (clients are not asked for "
        "certificates with tls)");
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ServerConfig::Validate() const {
  HIVT_RETURN_IF_ERROR(CheckFields(ConfigTable(), DraftOf(*this), ""));
  HIVT_RETURN_IF_ERROR(ValidateTls(tls, listen_address));
  if (absl::Status status = maps.osm.Validate(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("maps.osm: ", status.message()));
  }
  HIVT_RETURN_IF_ERROR(limits.Validate());
  HIVT_RETURN_IF_ERROR(sessions.Validate());
  // The lane limit is the HiVT predictor's to enforce, and its options say so.
  if (predictor.kind == "hivt") HIVT_RETURN_IF_ERROR(predictor.hivt.Validate());
  HIVT_RETURN_IF_ERROR(batching.Validate());
  if (batching.max_queued_scenes < limits.max_scenes_per_request) {
    return absl::InvalidArgumentError(absl::StrCat(
        "batching.max_queued_scenes: must be at least limits.max_scenes_per_request (",
        limits.max_scenes_per_request, "), or the largest requests could never be admitted"));
  }
  // A request within the limits must fit the queue, or it could never be admitted and would be
  // told to retry forever.
  const int64_t largest_request_agents =
      int64_t{limits.max_scenes_per_request} * limits.max_agents_per_scene;
  if (batching.max_queued_agents < largest_request_agents) {
    return absl::InvalidArgumentError(
        absl::StrCat("batching.max_queued_agents: must be at least limits.max_scenes_per_request × "
                     "limits.max_agents_per_scene (",
                     largest_request_agents, "), or the largest requests could never be admitted"));
  }
  if (batching.max_queued_bytes < 4 * int64_t{max_message_bytes}) {
    return absl::InvalidArgumentError(absl::StrCat(
        "batching.max_queued_mb: must hold four requests of server.max_message_bytes (",
        max_message_bytes >> 20,
        " MiB each; a request takes up to about 3x its size once decoded)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<ServerConfig> LoadServerConfig(const std::filesystem::path& path) {
  HIVT_ASSIGN_OR_RETURN(ConfigNode root, ConfigNode::ParseFile(path));
  absl::StatusOr<ServerConfig> config = FromRoot(root);
  if (!config.ok()) {
    return absl::Status(config.status().code(),
                        absl::StrCat(path.string(), ": ", config.status().message()));
  }
  return config;
}

absl::StatusOr<ServerConfig> ParseServerConfig(const std::string& yaml, const std::string& name) {
  HIVT_ASSIGN_OR_RETURN(ConfigNode root, ConfigNode::ParseString(yaml, name));
  return FromRoot(root);
}

std::string ToYaml(const ServerConfig& config, const std::filesystem::path& paths_relative_to) {
  std::string out;
  PrintFields(ConfigTable(), DraftOf(config), paths_relative_to, 0, out);
  return out;
}

map::Lanelet2Options Lanelet2Config::Options() const {
  map::Lanelet2Options options;
  options.lane_subtypes = absl::StrSplit(
      lane_subtypes, ',', [](absl::string_view subtype) { return !subtype.empty(); });
  options.max_piece_length_m = max_piece_length_m;
  return options;
}

map::RegionCacheOptions MapsConfig::Lanelet2CacheOptions() const {
  map::RegionCacheOptions options;
  options.preload = true;
  options.reload_on_change = lanelet2.reload_on_change;
  for (const Lanelet2Config::Preloaded& preloaded : lanelet2.maps) {
    std::optional<geo::CityFrameParams> frame;
    if (absl::StatusOr<geo::CityFrameParams> av2 = geo::FindAv2CityFrame(preloaded.region);
        av2.ok()) {
      frame = *av2;
    }
    for (const map::RegionConfig& region : osm.regions) {
      if (region.name == preloaded.region && region.frame) frame = *region.frame;
    }
    options.regions.emplace_back(preloaded.name, preloaded.file, std::move(frame));
  }
  options.load = [read = lanelet2.Options()](const map::RegionConfig& config, int64_t version) {
    return map::LoadLanelet2Region(config.osm_path, config.name, *config.frame, read, version);
  };
  return options;
}

}  // namespace hivt::server
