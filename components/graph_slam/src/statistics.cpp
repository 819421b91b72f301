#include <algorithm>
#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "kestrel/common/error.h"
#include "kestrel/graph_slam/graph_slam.h"

namespace kestrel::graph_slam {
namespace {
const char* kHeader =
    "node,stamp,features,in_dictionary,vocabulary_size,keypoint_ms,descriptor_ms,signature_ms,loop_closure_ms,"
    "optimization_ms,total_ms,loop_candidate,posterior,loop_accepted,loop_outcome";
}

void GraphSlam::write_statistics_csv(const std::string& path) const {
  std::ofstream out(path);
  if (!out) throw InputError(path, "", "cannot write statistics CSV");
  out << kHeader << '\n';
  char line[512];
  for (const auto& s : statistics()) {
    std::snprintf(line, sizeof line, "%d,%.6f,%d,%d,%zu,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d,%.6f,%d,%d\n", s.node, s.stamp,
                  s.features, s.in_dictionary ? 1 : 0, s.vocabulary_size, s.keypoint_ms, s.descriptor_ms,
                  s.signature_ms, s.loop_closure_ms, s.optimization_ms, s.total_ms, s.loop_candidate, s.posterior,
                  s.loop_accepted ? 1 : 0, s.loop_outcome);
    out << line;
  }
}

std::vector<NodeStatistics> read_statistics_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "", "cannot open statistics CSV");
  std::string line;
  if (!std::getline(in, line) || line.rfind("node,stamp,features", 0) != 0)
    throw InputError(path, "header", "not a Kestrel SLAM statistics CSV", 1);
  std::vector<NodeStatistics> out;
  int lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    for (char& c : line)
      if (c == ',') c = ' ';
    std::istringstream ss(line);
    NodeStatistics s;
    int in_dict = 0, accepted = 0;
    if (!(ss >> s.node >> s.stamp >> s.features >> in_dict >> s.vocabulary_size >> s.keypoint_ms >> s.descriptor_ms >>
          s.signature_ms >> s.loop_closure_ms >> s.optimization_ms >> s.total_ms >> s.loop_candidate >> s.posterior >>
          accepted))
      throw InputError(path, "row", "expected 14 or 15 numeric columns", lineno);
    // Column 15 (loop_outcome) is absent in files written before the consistency gate existed.
    if (!(ss >> s.loop_outcome)) s.loop_outcome = -1;
    s.in_dictionary = in_dict != 0;
    s.loop_accepted = accepted != 0;
    out.push_back(s);
  }
  if (out.empty()) throw InputError(path, "", "no rows");
  return out;
}

void plot_statistics(const std::vector<NodeStatistics>& stats, const std::string& png_path) {
  const int W = 1200, H = 600, left = 70, right = 20, top = 40, bottom = 50;
  cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
  double ymax = 1e-3;
  for (const auto& s : stats) ymax = std::max(ymax, s.total_ms);
  const int n = static_cast<int>(stats.size());
  auto px = [&](int i, double v) {
    const double x = n > 1 ? static_cast<double>(i) / (n - 1) : 0.0;
    return cv::Point(left + static_cast<int>(x * (W - left - right)),
                     H - bottom - static_cast<int>(std::min(v, ymax) / ymax * (H - top - bottom)));
  };
  struct Series {
    const char* name;
    cv::Scalar color;
    double NodeStatistics::*field;
  };
  const Series series[] = {{"keypoint detection", {0, 120, 255}, &NodeStatistics::keypoint_ms},
                           {"descriptor extraction", {0, 180, 0}, &NodeStatistics::descriptor_ms},
                           {"signature creation", {200, 120, 0}, &NodeStatistics::signature_ms},
                           {"loop closure", {180, 0, 180}, &NodeStatistics::loop_closure_ms},
                           {"optimisation", {0, 0, 220}, &NodeStatistics::optimization_ms},
                           {"total", {0, 0, 0}, &NodeStatistics::total_ms}};
  int legend_y = top + 15;
  for (const auto& se : series) {
    std::vector<cv::Point> pts;
    for (int i = 0; i < n; ++i) pts.push_back(px(i, stats[i].*(se.field)));
    if (pts.size() >= 2) cv::polylines(img, pts, false, se.color, 1, cv::LINE_AA);
    cv::line(img, {W - 230, legend_y - 4}, {W - 205, legend_y - 4}, se.color, 2);
    cv::putText(img, se.name, {W - 200, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, se.color, 1, cv::LINE_AA);
    legend_y += 18;
  }
  for (int i = 0; i < n; ++i)
    if (stats[i].loop_accepted) cv::circle(img, px(i, stats[i].total_ms), 4, cv::Scalar(0, 0, 255), 1);
  cv::rectangle(img, {left, top}, {W - right, H - bottom}, cv::Scalar(0, 0, 0), 1);
  char buf[96];
  std::snprintf(buf, sizeof buf, "%.1f ms", ymax);
  cv::putText(img, buf, {5, top + 5}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  cv::putText(img, "0", {left - 15, H - bottom}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1);
  std::snprintf(buf, sizeof buf, "node (0..%d); circles: accepted loop closures", n - 1);
  cv::putText(img, buf, {left, H - 15}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, "SLAM time per node [ms]", {left, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1,
              cv::LINE_AA);
  bool ok = false;
  try {
    ok = cv::imwrite(png_path, img);
  } catch (const cv::Exception&) {
    ok = false;
  }
  if (!ok) throw InputError(png_path, "", "cannot write plot");
}

}  // namespace kestrel::graph_slam
