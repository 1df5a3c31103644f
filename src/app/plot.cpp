// SVG plotting: linear x, log10 y, decade grid lines, a legend.
#include "app/plot.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/numeric.h"

namespace baker {

std::string svgLogPlot(const std::string& title, const std::string& xLabel,
                       const std::string& yLabel, const std::vector<PlotSeries>& series) {
  const double W = 720, H = 440, left = 80, right = 20, top = 40, bottom = 60;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (const auto& s : series)
    for (auto [x, y] : s.points) {
      if (!(y > 0) || !std::isfinite(x)) continue;
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, std::log10(y));
      y1 = std::max(y1, std::log10(y));
    }
  if (x0 > x1) x0 = 0, x1 = 1, y0 = -1, y1 = 0;
  if (x1 - x0 <= 0) x1 = x0 + 1;
  y0 = std::floor(y0);
  y1 = std::ceil(y1);
  if (y1 <= y0) y1 = y0 + 1;
  auto px = [&](double x) { return left + (x - x0) / (x1 - x0) * (W - left - right); };
  auto py = [&](double ly) { return top + (y1 - ly) / (y1 - y0) * (H - top - bottom); };
  std::string s = fmt::format(
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{}\" height=\"{}\" "
      "font-family=\"sans-serif\" "
      "font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
      W, H);
  s += fmt::format("<text x=\"{}\" y=\"24\" font-size=\"15\" text-anchor=\"middle\">{}</text>\n",
                   W / 2, title);
  for (double d = y0; d <= y1 + eps::kGridCountSlack; d += 1.0) {
    s += fmt::format("<line x1=\"{}\" y1=\"{:.1f}\" x2=\"{}\" y2=\"{:.1f}\" stroke=\"#ddd\"/>\n",
                     left, py(d), W - right, py(d));
    s += fmt::format("<text x=\"{}\" y=\"{:.1f}\" text-anchor=\"end\">1e{}</text>\n", left - 6,
                     py(d) + 4, int(d));
  }
  for (int k = 0; k <= 5; ++k) {
    const double x = x0 + (x1 - x0) * k / 5;
    s += fmt::format("<text x=\"{:.1f}\" y=\"{}\" text-anchor=\"middle\">{:.3g}</text>\n", px(x),
                     H - bottom + 18, x);
  }
  s += fmt::format(
      "<rect x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\" fill=\"none\" stroke=\"black\"/>\n", left,
      top, W - left - right, H - top - bottom);
  s += fmt::format("<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>\n",
                   (left + W - right) / 2, H - 18, xLabel);
  s += fmt::format(
      "<text x=\"18\" y=\"{}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {})\">{}</text>\n",
      (top + H - bottom) / 2, (top + H - bottom) / 2, yLabel);
  int row = 0;
  for (const auto& ser : series) {
    std::string pts;
    for (auto [x, y] : ser.points)
      if (y > 0 && std::isfinite(x)) pts += fmt::format("{:.1f},{:.1f} ", px(x), py(std::log10(y)));
    s += fmt::format("<polyline fill=\"none\" stroke=\"{}\" stroke-width=\"2\" points=\"{}\"/>\n",
                     ser.colour, pts);
    for (size_t k = 0; k < ser.labels.size() && k < ser.points.size(); ++k) {
      const auto [x, y] = ser.points[k];
      if (!(y > 0) || !std::isfinite(x)) continue;
      const bool nearRight = px(x) > W - right - 60;  // keep the label inside the frame
      s += fmt::format(
          "<circle cx=\"{:.1f}\" cy=\"{:.1f}\" r=\"3.5\" fill=\"{}\"/><text x=\"{:.1f}\" "
          "y=\"{:.1f}\" "
          "font-size=\"11\" text-anchor=\"{}\">{}</text>\n",
          px(x), py(std::log10(y)), ser.colour, px(x) + (nearRight ? -6 : 6), py(std::log10(y)) - 6,
          nearRight ? "end" : "start", ser.labels[k]);
    }
    s += fmt::format(
        "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"{}\" stroke-width=\"3\"/>",
        W - right - 190, top + 16 + 18 * row, W - right - 165, top + 16 + 18 * row, ser.colour);
    s += fmt::format("<text x=\"{}\" y=\"{}\">{}</text>\n", W - right - 160, top + 20 + 18 * row,
                     ser.name);
    ++row;
  }
  return s + "</svg>\n";
}

std::string convergenceSvg(const nlohmann::json& r) {
  std::vector<PlotSeries> series;
  for (auto [key, label, colour, measure] :
       {std::tuple{"progressive", "progressive: unshot fraction", "#c0392b", "unshot_fraction"},
        std::tuple{"gauss_seidel", "Gauss-Seidel: residual", "#2471a3", "residual"},
        std::tuple{"hierarchical", "hierarchical: residual (time includes making its links)",
                   "#1e8449", "residual"}}) {
    PlotSeries s{label, colour, {}, {}};
    for (const auto& h : r["compare"][key]["history"])
      s.points.push_back({h["time_s"].get<double>(), h[measure].get<double>()});
    series.push_back(std::move(s));
  }
  return svgLogPlot(fmt::format("Convergence: {}", r["scene"]["file"].get<std::string>()),
                    "solve time (s)", "convergence measure", series);
}

}  // namespace baker
