#include "kestrel/evaluation/trajectory_plot.h"

#include <algorithm>
#include <cstdio>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "kestrel/common/error.h"

namespace kestrel::evaluation {
namespace {

struct Range {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -std::numeric_limits<double>::infinity();
  void add(double v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
  double span() const { return std::max(hi - lo, 1e-9); }
};

// Maps data coordinates into a pixel rectangle.
struct Panel {
  cv::Rect box;
  Range x, y;
  cv::Point to_px(double vx, double vy) const {
    const double u = (vx - x.lo) / x.span();
    const double v = (vy - y.lo) / y.span();
    return {box.x + static_cast<int>(u * box.width), box.y + box.height - static_cast<int>(v * box.height)};
  }
  void frame(cv::Mat& img, const std::string& label) const {
    cv::rectangle(img, box, cv::Scalar(0, 0, 0), 1);
    cv::putText(img, label, {box.x + 4, box.y + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.45, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.2f", y.hi);
    cv::putText(img, buf, {box.x - 58, box.y + 10}, cv::FONT_HERSHEY_SIMPLEX, 0.35, cv::Scalar(60, 60, 60), 1);
    std::snprintf(buf, sizeof buf, "%.2f", y.lo);
    cv::putText(img, buf, {box.x - 58, box.y + box.height}, cv::FONT_HERSHEY_SIMPLEX, 0.35,
                cv::Scalar(60, 60, 60), 1);
  }
};

void polyline(cv::Mat& img, const Panel& p, const std::vector<cv::Point2d>& pts, const cv::Scalar& color) {
  std::vector<cv::Point> px;
  px.reserve(pts.size());
  for (const auto& q : pts) px.push_back(p.to_px(q.x, q.y));
  if (px.size() >= 2) cv::polylines(img, px, false, color, 1, cv::LINE_AA);
}

}  // namespace

void plot_trajectories(const std::string& png_path, const Trajectory& ref, const Trajectory& est,
                       const PlotOptions& options) {
  if (ref.empty()) throw std::invalid_argument("plot: empty ground-truth trajectory");
  cv::Mat img(options.height, options.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar gt_color(150, 150, 150), est_color(200, 80, 0);
  const int margin = 70, top = 40;
  const int left_w = options.width / 2 - margin - 20;

  // Top view with equal scale on both axes.
  Panel top_view;
  for (const auto* traj : {&ref, &est})
    for (const auto& s : *traj) {
      top_view.x.add(s.T_world_body.translation().x());
      top_view.y.add(s.T_world_body.translation().y());
    }
  const int side = std::min(left_w, options.height - top - margin);
  top_view.box = cv::Rect(margin, top, side, side);
  const double span = std::max(top_view.x.span(), top_view.y.span()) * 1.05;
  const double cx = 0.5 * (top_view.x.lo + top_view.x.hi), cy = 0.5 * (top_view.y.lo + top_view.y.hi);
  top_view.x = {cx - span / 2, cx + span / 2};
  top_view.y = {cy - span / 2, cy + span / 2};
  auto xy = [](const Trajectory& t) {
    std::vector<cv::Point2d> v;
    for (const auto& s : t) v.emplace_back(s.T_world_body.translation().x(), s.T_world_body.translation().y());
    return v;
  };
  polyline(img, top_view, xy(ref), gt_color);
  polyline(img, top_view, xy(est), est_color);
  top_view.frame(img, "top view x-y [m]  (grey: ground truth, blue: estimate)");

  // x, y, z versus time.
  const int right_x = options.width / 2 + margin / 2;
  const int panel_h = (options.height - top - margin) / 3 - 10;
  const char* names[] = {"x [m] vs t [s]", "y [m] vs t [s]", "z [m] vs t [s]"};
  for (int axis = 0; axis < 3; ++axis) {
    Panel p;
    p.box = cv::Rect(right_x, top + axis * (panel_h + 15), options.width - right_x - 20, panel_h);
    for (const auto* traj : {&ref, &est})
      for (const auto& s : *traj) {
        p.x.add(s.t);
        p.y.add(s.T_world_body.translation()[axis]);
      }
    auto series = [axis](const Trajectory& t) {
      std::vector<cv::Point2d> v;
      for (const auto& s : t) v.emplace_back(s.t, s.T_world_body.translation()[axis]);
      return v;
    };
    polyline(img, p, series(ref), gt_color);
    polyline(img, p, series(est), est_color);
    p.frame(img, names[axis]);
  }
  if (!options.title.empty())
    cv::putText(img, options.title, {margin, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
  bool ok = false;
  try {
    ok = cv::imwrite(png_path, img);
  } catch (const cv::Exception& e) {
    throw InputError(png_path, "", std::string("cannot write plot: ") + e.what());
  }
  if (!ok) throw InputError(png_path, "", "cannot write plot");
}

}  // namespace kestrel::evaluation
