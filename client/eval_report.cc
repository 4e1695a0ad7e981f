#include "eval_report.h"

#include <algorithm>
#include <cmath>
#include <set>

#include <absl/strings/numbers.h>
#include <absl/strings/str_cat.h>
#include <absl/strings/str_format.h>
#include <absl/strings/str_split.h>

#include "common/xml_escape.h"

namespace hivt::client {
namespace {

constexpr int kHorizonSeconds[] = {1, 2, 3, 4, 5, 6};
constexpr int kModeCounts[] = {1, 6};
constexpr const char* kCsvHeader =
    "label,group,class,k,horizon_s,count,min_ade_m,min_fde_m,miss_rate,brier_min_fde_m";

const EvalRow* Find(const std::vector<EvalRow>& rows, const std::string& label,
                    const std::string& agent_class, int horizon_s) {
  for (const EvalRow& row : rows) {
    if (row.label == label && row.key.group == "all" && row.key.agent_class == agent_class &&
        row.key.k == 6 && row.key.horizon_steps == horizon_s * kHorizonStepsPerSecond) {
      return &row;
    }
  }
  return nullptr;
}

// A round axis maximum above `value`: 1, 2 or 5 times a power of ten.
double NiceCeiling(double value) {
  if (!(value > 0.0)) return 1.0;
  const double power = std::pow(10.0, std::floor(std::log10(value)));
  for (double step : {1.0, 2.0, 5.0, 10.0}) {
    if (step * power >= value) return step * power;
  }
  return 10.0 * power;
}

constexpr const char* kColours[] = {"#1f77b4", "#ff7f0e", "#2ca02c", "#7f7f7f",
                                    "#9467bd", "#8c564b", "#e377c2", "#17becf"};

struct Panel {
  double left, top, width, height, y_max;
  double Y(double value) const { return top + height * (1.0 - value / y_max); }
};

void Axes(std::string& svg, const Panel& panel, const std::string& title,
          const std::string& y_label) {
  absl::StrAppendFormat(
      &svg, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"14\" font-weight=\"bold\">%s</text>\n",
      panel.left, panel.top - 14, XmlEscape(title));
  for (int tick = 0; tick <= 5; ++tick) {
    const double value = panel.y_max * tick / 5.0;
    const double y = panel.Y(value);
    absl::StrAppendFormat(
        &svg,
        "<line x1=\"%.1f\" y1=\"%.1f\" x2=\"%.1f\" y2=\"%.1f\" stroke=\"#ddd\"/>\n"
        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" text-anchor=\"end\">%g</text>\n",
        panel.left, y, panel.left + panel.width, y, panel.left - 4, y + 4, value);
  }
  absl::StrAppendFormat(&svg,
                        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" transform=\"rotate(-90 %.1f "
                        "%.1f)\" text-anchor=\"middle\">%s</text>\n",
                        panel.left - 34, panel.top + panel.height / 2, panel.left - 34,
                        panel.top + panel.height / 2, XmlEscape(y_label));
}

// `full` (scored over the whole future) at the first `steps` steps, with the same best mode.
scene::AgentScore AtHorizon(const scene::AgentScore& full, size_t steps) {
  scene::AgentScore score;
  score.best_rank = full.best_rank;
  score.best_probability = full.best_probability;
  score.error_by_step_m.assign(full.error_by_step_m.begin(),
                               full.error_by_step_m.begin() + static_cast<long>(steps));
  double sum = 0.0;
  for (double error : score.error_by_step_m) sum += error;
  score.min_ade_m = sum / static_cast<double>(steps);
  score.min_fde_m = score.error_by_step_m.back();
  score.miss = score.min_fde_m > scene::kMissThresholdM;
  score.brier_min_fde_m =
      score.min_fde_m + (1.0 - score.best_probability) * (1.0 - score.best_probability);
  return score;
}

}  // namespace

void EvalReport::Add(const scene::AgentForecast& ranked,
                     const std::vector<std::array<double, 2>>& truth, scene::ObjectType type,
                     int object_category) {
  std::vector<std::string> groups = {"all"};
  if (object_category >= 2) groups.push_back("scored");
  if (object_category == 3) groups.push_back("focal");
  const std::string type_name(scene::ObjectTypeName(type));
  if (truth.empty()) return;
  for (int k : kModeCounts) {
    if (k > static_cast<int>(ranked.modes.size())) continue;
    // One best mode for every horizon: the best-endpoint mode over the whole future
    // (docs/spec/preprocessing.md 12: per-horizon curves follow |P[r*, t] - G[t]| of the same
    // mode).
    const scene::AgentScore full = scene::ScoreAgent(ranked, truth, k);
    for (int seconds : kHorizonSeconds) {
      const size_t steps = static_cast<size_t>(seconds * kHorizonStepsPerSecond);
      if (steps > truth.size()) continue;
      const scene::AgentScore score = AtHorizon(full, steps);
      for (const std::string& group : groups) {
        for (const std::string& agent_class : {std::string("all"), type_name}) {
          metrics_[EvalKey{group, agent_class, k, static_cast<int>(steps)}].Add(score);
        }
      }
    }
  }
}

scene::MetricSummary EvalReport::Summary(const EvalKey& key) const {
  const auto found = metrics_.find(key);
  return found == metrics_.end() ? scene::MetricSummary{} : found->second.Summary();
}

std::string EvalReport::Csv(const std::string& label) const {
  std::string csv = absl::StrCat(kCsvHeader, "\n");
  for (const auto& [key, accumulator] : metrics_) {
    const scene::MetricSummary s = accumulator.Summary();
    absl::StrAppendFormat(&csv, "%s,%s,%s,%d,%g,%d,%.4f,%.4f,%.4f,%.4f\n", label, key.group,
                          key.agent_class, key.k,
                          static_cast<double>(key.horizon_steps) / kHorizonStepsPerSecond, s.count,
                          s.min_ade_m, s.min_fde_m, s.miss_rate, s.brier_min_fde_m);
  }
  return csv;
}

absl::StatusOr<std::vector<EvalRow>> ParseEvalCsv(absl::string_view text, const std::string& name) {
  std::vector<EvalRow> rows;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n', absl::SkipEmpty())) {
    ++line_number;
    if (line_number == 1) {
      if (line != kCsvHeader) {
        return absl::InvalidArgumentError(
            absl::StrCat(name, ":1: expected the header '", kCsvHeader, "'"));
      }
      continue;
    }
    const std::vector<std::string> fields = absl::StrSplit(line, ',');
    const auto fail = [&](const std::string& what) {
      return absl::InvalidArgumentError(absl::StrCat(name, ":", line_number, ": ", what));
    };
    if (fields.size() != 10) return fail(absl::StrCat("expected 10 fields, got ", fields.size()));
    EvalRow row;
    row.label = fields[0];
    row.key.group = fields[1];
    row.key.agent_class = fields[2];
    double horizon_s = 0.0;
    if (!absl::SimpleAtoi(fields[3], &row.key.k)) return fail("k: not an integer");
    if (!absl::SimpleAtod(fields[4], &horizon_s)) return fail("horizon_s: not a number");
    row.key.horizon_steps = static_cast<int>(std::lround(horizon_s * kHorizonStepsPerSecond));
    if (!absl::SimpleAtoi(fields[5], &row.summary.count)) return fail("count: not an integer");
    if (!absl::SimpleAtod(fields[6], &row.summary.min_ade_m) ||
        !absl::SimpleAtod(fields[7], &row.summary.min_fde_m) ||
        !absl::SimpleAtod(fields[8], &row.summary.miss_rate) ||
        !absl::SimpleAtod(fields[9], &row.summary.brier_min_fde_m)) {
      return fail("a metric is not a number");
    }
    rows.push_back(std::move(row));
  }
  if (line_number == 0) return absl::InvalidArgumentError(absl::StrCat(name, ": empty"));
  return rows;
}

std::string EvalChartSvg(const std::vector<EvalRow>& rows) {
  std::vector<std::string> labels;
  for (const EvalRow& row : rows) {
    if (std::find(labels.begin(), labels.end(), row.label) == labels.end())
      labels.push_back(row.label);
  }
  // Classes in a fixed order (the AV2 road users first), then "all".
  std::vector<std::string> classes;
  for (const char* name : {"vehicle", "pedestrian", "cyclist", "motorcyclist", "bus"}) {
    for (const std::string& label : labels) {
      if (Find(rows, label, name, 6) != nullptr) {
        classes.push_back(name);
        break;
      }
    }
  }
  classes.push_back("all");

  double bar_max = 0.0, line_max = 0.0;
  for (const std::string& label : labels) {
    for (const std::string& c : classes) {
      if (const EvalRow* row = Find(rows, label, c, 6))
        bar_max = std::max(bar_max, row->summary.min_fde_m);
    }
    for (int seconds : kHorizonSeconds) {
      if (const EvalRow* row = Find(rows, label, "vehicle", seconds)) {
        line_max = std::max(line_max, row->summary.min_fde_m);
      }
    }
  }
  const double width = 960, height = 420;
  std::string svg = absl::StrFormat(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%g\" height=\"%g\" "
      "font-family=\"sans-serif\">\n<rect width=\"100%%\" height=\"100%%\" fill=\"white\"/>\n",
      width, height);

  const Panel bars{70, 50, 480, 280, NiceCeiling(bar_max * 1.05)};
  Axes(svg, bars, "minFDE6 at 6 s by class (m)", "minFDE6 (m)");
  const double group_width = bars.width / static_cast<double>(classes.size());
  const double bar_width =
      group_width * 0.8 / static_cast<double>(std::max<size_t>(labels.size(), 1));
  for (size_t c = 0; c < classes.size(); ++c) {
    const double group_left = bars.left + group_width * static_cast<double>(c) + group_width * 0.1;
    int count = 0;
    for (size_t l = 0; l < labels.size(); ++l) {
      const EvalRow* row = Find(rows, labels[l], classes[c], 6);
      if (row == nullptr) continue;
      count = std::max(count, row->summary.count);
      const double x = group_left + bar_width * static_cast<double>(l);
      const double y = bars.Y(row->summary.min_fde_m);
      absl::StrAppendFormat(
          &svg,
          "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"%s\">"
          "<title>%s %s: %.3f m</title></rect>\n",
          x, y, bar_width * 0.92, bars.top + bars.height - y, kColours[l % std::size(kColours)],
          XmlEscape(labels[l]), XmlEscape(classes[c]), row->summary.min_fde_m);
    }
    absl::StrAppendFormat(
        &svg,
        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"12\" text-anchor=\"middle\">%s</text>\n"
        "<text x=\"%.1f\" y=\"%.1f\" font-size=\"10\" text-anchor=\"middle\" "
        "fill=\"#555\">n=%d</text>\n",
        group_left + group_width * 0.4, bars.top + bars.height + 16, XmlEscape(classes[c]),
        group_left + group_width * 0.4, bars.top + bars.height + 30, count);
  }

  const Panel lines{640, 50, 290, 280, NiceCeiling(line_max * 1.05)};
  Axes(svg, lines, "vehicles: error of the 6 s best of 6 by horizon (m)", "error (m)");
  const auto x_of = [&lines](int seconds) {
    return lines.left + lines.width * (seconds - 1) / 5.0;
  };
  for (int seconds : kHorizonSeconds) {
    absl::StrAppendFormat(
        &svg, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"11\" text-anchor=\"middle\">%d s</text>\n",
        x_of(seconds), lines.top + lines.height + 16, seconds);
  }
  for (size_t l = 0; l < labels.size(); ++l) {
    std::string points;
    for (int seconds : kHorizonSeconds) {
      if (const EvalRow* row = Find(rows, labels[l], "vehicle", seconds)) {
        absl::StrAppendFormat(&points, "%.1f,%.1f ", x_of(seconds),
                              lines.Y(row->summary.min_fde_m));
      }
    }
    absl::StrAppendFormat(
        &svg, "<polyline points=\"%s\" fill=\"none\" stroke=\"%s\" stroke-width=\"2\"/>\n", points,
        kColours[l % std::size(kColours)]);
  }

  for (size_t l = 0; l < labels.size(); ++l) {
    const double x = 70 + 150 * static_cast<double>(l);
    absl::StrAppendFormat(&svg,
                          "<rect x=\"%.1f\" y=\"%.1f\" width=\"14\" height=\"14\" fill=\"%s\"/>\n"
                          "<text x=\"%.1f\" y=\"%.1f\" font-size=\"12\">%s</text>\n",
                          x, height - 40, kColours[l % std::size(kColours)], x + 20, height - 28,
                          XmlEscape(labels[l]));
  }
  svg += "</svg>\n";
  return svg;
}

}  // namespace hivt::client
