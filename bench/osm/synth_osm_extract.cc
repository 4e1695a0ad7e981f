// synth_osm_extract: writes a synthetic country-scale .osm.pbf for the tiled store benchmark: a
// square street grid (100 m blocks, a node every 20 m) around a WGS84 centre, with the tags of
// real extracts: primary roads every 10th line, secondary every 5th, residential between
// (some oneway, some oneway=-1), names, maxspeed, lanes, surface, and traffic signals where two
// main roads cross. No header bounding box, so a store's area is the hull of the roads.
//
//   synth_osm_extract --out FILE.osm.pbf [--blocks 1490] [--lat 48.0] [--lon 9.0]
//
// (B + 1) (9 B + 1) nodes for B blocks a side: 1490 blocks, 149 km, make 20 M nodes.
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>

#include <osmium/builder/osm_object_builder.hpp>
#include <osmium/io/pbf_output.hpp>
#include <osmium/io/writer.hpp>
#include <osmium/memory/buffer.hpp>
#include <osmium/osm/location.hpp>

namespace {

constexpr double kBlockM = 100.0;
constexpr int kNodesPerBlock = 5;  // a node every 20 m
constexpr int kBlocksPerWay = 10;  // ways of about 1 km
constexpr size_t kFlushBytes = size_t{32} << 20;

struct Grid {
  int64_t blocks = 1490;
  double center_lat_deg = 48.0;
  double center_lon_deg = 9.0;

  int64_t lines() const { return blocks + 1; }  // per direction
  int64_t nodes_per_line() const { return blocks * kNodesPerBlock + 1; }
  // Horizontal line j owns its nodes, the crossings included; vertical line i owns the others.
  int64_t HorizontalNode(int64_t j, int64_t k) const { return 1 + j * nodes_per_line() + k; }
  int64_t VerticalNode(int64_t i, int64_t k) const {
    if (k % kNodesPerBlock == 0) return HorizontalNode(k / kNodesPerBlock, i * kNodesPerBlock);
    const int64_t own_per_line = nodes_per_line() - lines();
    return 1 + lines() * nodes_per_line() + i * own_per_line + (k - k / kNodesPerBlock - 1);
  }
  osmium::Location At(double x_m, double y_m) const {
    const double half = blocks * kBlockM / 2;
    const double lat = center_lat_deg + (y_m - half) / 111320.0;
    const double lon =
        center_lon_deg + (x_m - half) / (111320.0 * std::cos(center_lat_deg * M_PI / 180.0));
    return osmium::Location(lon, lat);
  }
};

// Primary every 10th line, secondary every 5th, residential otherwise.
const char* HighwayOf(int64_t line) {
  return line % 10 == 0 ? "primary" : line % 5 == 0 ? "secondary" : "residential";
}

class OutputBuffer {
 public:
  explicit OutputBuffer(osmium::io::Writer& writer) : writer_(writer) {}
  osmium::memory::Buffer& buffer() { return buffer_; }
  void Commit() {
    buffer_.commit();
    if (buffer_.committed() > kFlushBytes) Flush();
  }
  void Flush() {
    writer_(std::move(buffer_));
    buffer_ =
        osmium::memory::Buffer(kFlushBytes + (1 << 20), osmium::memory::Buffer::auto_grow::yes);
  }

 private:
  osmium::io::Writer& writer_;
  osmium::memory::Buffer buffer_{kFlushBytes + (1 << 20), osmium::memory::Buffer::auto_grow::yes};
};

void AddNode(OutputBuffer& out, int64_t id, osmium::Location location, bool signals) {
  {
    osmium::builder::NodeBuilder builder(out.buffer());
    builder.set_id(id).set_version(1).set_changeset(1).set_uid(1).set_timestamp(1700000000);
    builder.set_location(location);
    builder.set_user("synth");
    if (signals) {
      osmium::builder::TagListBuilder tags(builder);
      tags.add_tag("highway", "traffic_signals");
    }
  }
  out.Commit();
}

void AddWay(OutputBuffer& out, int64_t id, int64_t line, const char* axis, int64_t first_node,
            int64_t num_nodes, const Grid& grid, bool vertical) {
  {
    osmium::builder::WayBuilder builder(out.buffer());
    builder.set_id(id).set_version(1).set_changeset(1).set_uid(1).set_timestamp(1700000000);
    builder.set_user("synth");
    {
      osmium::builder::WayNodeListBuilder refs(builder);
      for (int64_t k = first_node; k < first_node + num_nodes; ++k) {
        refs.add_node_ref(vertical ? grid.VerticalNode(line, k) : grid.HorizontalNode(line, k));
      }
    }
    osmium::builder::TagListBuilder tags(builder);
    const char* highway = HighwayOf(line);
    tags.add_tag("highway", highway);
    const std::string name = std::string(axis) + " " + std::to_string(line);
    tags.add_tag("name", name.c_str());
    tags.add_tag("surface", "asphalt");
    if (std::strcmp(highway, "residential") == 0) {
      tags.add_tag("maxspeed", "30");
      if (line % 13 == 0) {
        tags.add_tag("oneway", "-1");
      } else if (line % 7 == 0) {
        tags.add_tag("oneway", "yes");
      }
    } else {
      tags.add_tag("maxspeed", line % 10 == 0 ? "70" : "50");
      tags.add_tag("lanes", "2");
    }
  }
  out.Commit();
}

}  // namespace

int main(int argc, char** argv) {
  Grid grid;
  std::string out_file;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&] { return i + 1 < argc ? std::string(argv[++i]) : std::string(); };
    if (arg == "--out") {
      out_file = value();
    } else if (arg == "--blocks") {
      grid.blocks = std::atoll(value().c_str());
    } else if (arg == "--lat") {
      grid.center_lat_deg = std::atof(value().c_str());
    } else if (arg == "--lon") {
      grid.center_lon_deg = std::atof(value().c_str());
    } else {
      std::fprintf(stderr,
                   "usage: synth_osm_extract --out FILE.osm.pbf [--blocks N] [--lat D] "
                   "[--lon D]\n");
      return 2;
    }
  }
  if (out_file.empty() || grid.blocks < 1 || grid.blocks > 5000) {
    std::fprintf(stderr, "synth_osm_extract: --out is required, --blocks within [1, 5000]\n");
    return 2;
  }
  const auto start = std::chrono::steady_clock::now();
  osmium::io::Header header;
  header.set("generator", "hivt bench/osm/synth_osm_extract (synthetic, not OpenStreetMap)");
  osmium::io::Writer writer(out_file, header, osmium::io::overwrite::allow);
  OutputBuffer out(writer);
  int64_t nodes = 0;
  for (int64_t j = 0; j < grid.lines(); ++j) {
    for (int64_t k = 0; k < grid.nodes_per_line(); ++k) {
      const bool crossing = k % kNodesPerBlock == 0;
      const int64_t i = k / kNodesPerBlock;
      const bool signals = crossing && j % 5 == 0 && i % 5 == 0;
      AddNode(out, grid.HorizontalNode(j, k),
              grid.At(static_cast<double>(k) * kBlockM / kNodesPerBlock, j * kBlockM), signals);
      ++nodes;
    }
  }
  for (int64_t i = 0; i < grid.lines(); ++i) {
    for (int64_t k = 0; k < grid.nodes_per_line(); ++k) {
      if (k % kNodesPerBlock == 0) continue;
      AddNode(out, grid.VerticalNode(i, k),
              grid.At(i * kBlockM, static_cast<double>(k) * kBlockM / kNodesPerBlock), false);
      ++nodes;
    }
  }
  int64_t way_id = 1;
  const int64_t span = kBlocksPerWay * kNodesPerBlock;
  for (int vertical = 0; vertical < 2; ++vertical) {
    for (int64_t line = 0; line < grid.lines(); ++line) {
      for (int64_t first = 0; first + 1 < grid.nodes_per_line(); first += span) {
        const int64_t count = std::min(span + 1, grid.nodes_per_line() - first);
        AddWay(out, way_id++, line, vertical ? "North" : "East", first, count, grid, vertical != 0);
      }
    }
  }
  out.Flush();
  writer.close();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%s: %lld nodes, %lld ways, %.0f km a side, %.1f s\n", out_file.c_str(),
              static_cast<long long>(nodes), static_cast<long long>(way_id - 1),
              grid.blocks * kBlockM / 1000.0, seconds);
  return 0;
}
