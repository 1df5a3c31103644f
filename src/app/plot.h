// Minimal SVG line plots (log-scaled y) for convergence and sweep reports: no dependency, and
// any browser or image viewer shows them.
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

namespace baker {

struct PlotSeries {
  std::string name, colour;
  std::vector<std::pair<double, double>> points;  // (x, y), y > 0
  std::vector<std::string> labels;                // optional, one per point: drawn beside a dot
};

std::string svgLogPlot(const std::string& title, const std::string& xLabel,
                       const std::string& yLabel, const std::vector<PlotSeries>& series);

// The compare report's two histories: convergence measure against time.
std::string convergenceSvg(const nlohmann::json& compareReport);

}  // namespace baker
