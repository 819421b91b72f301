#include "kestrel/octomap_mapper/map_render.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace kestrel::octomap_mapper {
namespace {

struct Voxel {
  double x, y, z, size;
  bool occupied;
};

cv::Vec3b jet(double t) {
  static cv::Mat lut;
  if (lut.empty()) {
    cv::Mat ramp(1, 256, CV_8UC1);
    for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(0, i) = static_cast<uint8_t>(i);
    cv::applyColorMap(ramp, lut, cv::COLORMAP_JET);
  }
  const int i = std::clamp(static_cast<int>(std::lround(t * 255.0)), 0, 255);
  return lut.at<cv::Vec3b>(0, i);
}

}  // namespace

cv::Mat render_map(const octomap::OcTree& tree, const RenderOverlays& overlays, const RenderOptions& options) {
  std::vector<Voxel> voxels;
  double lo[3] = {std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
                  std::numeric_limits<double>::infinity()};
  double hi[3] = {-lo[0], -lo[1], -lo[2]};
  auto grow = [&](double x, double y, double z, double half) {
    const double p[3] = {x, y, z};
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::min(lo[i], p[i] - half);
      hi[i] = std::max(hi[i], p[i] + half);
    }
  };
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    const bool occ = tree.isNodeOccupied(*it);
    if (!occ && !options.draw_free) continue;
    const octomap::point3d c = it.getCoordinate();
    voxels.push_back({c.x(), c.y(), c.z(), it.getSize(), occ});
    if (occ) grow(c.x(), c.y(), c.z(), it.getSize() / 2);
  }
  for (const auto* list : {&overlays.trajectory, &overlays.path})
    for (const Eigen::Vector3d& p : *list) grow(p.x(), p.y(), p.z(), 0.0);
  if (!std::isfinite(lo[0])) throw std::invalid_argument("render_map: nothing to draw (no occupied voxels)");
  const double z_lo = lo[2], z_hi = hi[2];
  for (int i = 0; i < 3; ++i) {  // a little air around the content
    lo[i] -= 0.5;
    hi[i] += 0.5;
  }
  const int margin = 40;
  const double w_m = hi[0] - lo[0];
  double ppm = options.pixels_per_metre;
  if (!(ppm > 0.0)) ppm = (options.max_width - 2 * margin) / w_m;
  ppm = std::min(ppm, 4000.0 / std::max(hi[1] - lo[1] + hi[2] - lo[2], 1e-3));
  const int top_h = static_cast<int>(std::ceil((hi[1] - lo[1]) * ppm));
  const int side_h = static_cast<int>(std::ceil((hi[2] - lo[2]) * ppm));
  const int width = static_cast<int>(std::ceil(w_m * ppm)) + 2 * margin;
  const int height = top_h + side_h + 3 * margin;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int top_y0 = margin, side_y0 = 2 * margin + top_h;
  // Image coordinates: top view x right / y up; side view x right / z up.
  auto top_px = [&](double x, double y) {
    return cv::Point2d(margin + (x - lo[0]) * ppm, top_y0 + (hi[1] - y) * ppm);
  };
  auto side_px = [&](double x, double z) {
    return cv::Point2d(margin + (x - lo[0]) * ppm, side_y0 + (hi[2] - z) * ppm);
  };
  if (options.draw_grid) {
    const cv::Scalar grid(225, 225, 225);
    for (double x = std::ceil(lo[0]); x <= hi[0]; x += 1.0) {
      cv::line(img, top_px(x, lo[1]), top_px(x, hi[1]), grid, 1);
      cv::line(img, side_px(x, lo[2]), side_px(x, hi[2]), grid, 1);
    }
    for (double y = std::ceil(lo[1]); y <= hi[1]; y += 1.0) cv::line(img, top_px(lo[0], y), top_px(hi[0], y), grid, 1);
    for (double z = std::ceil(lo[2]); z <= hi[2]; z += 1.0)
      cv::line(img, side_px(lo[0], z), side_px(hi[0], z), grid, 1);
  }
  auto colour = [&](const Voxel& v) {
    if (!v.occupied) return cv::Vec3b(215, 215, 215);
    return jet(z_hi > z_lo ? (v.z - z_lo) / (z_hi - z_lo) : 0.5);
  };
  auto fill = [&](cv::Point2d a, cv::Point2d b, const cv::Vec3b& c) {
    cv::rectangle(img, cv::Point(static_cast<int>(std::floor(std::min(a.x, b.x))), static_cast<int>(std::floor(std::min(a.y, b.y)))),
                  cv::Point(static_cast<int>(std::ceil(std::max(a.x, b.x))) - 1, static_cast<int>(std::ceil(std::max(a.y, b.y))) - 1),
                  cv::Scalar(c[0], c[1], c[2]), cv::FILLED);
  };
  // Top view: free first, then occupied from low to high so the highest voxel is what one sees.
  std::sort(voxels.begin(), voxels.end(), [](const Voxel& a, const Voxel& b) {
    return a.occupied != b.occupied ? !a.occupied : a.z < b.z;
  });
  for (const Voxel& v : voxels) {
    const double h = v.size / 2;
    fill(top_px(v.x - h, v.y - h), top_px(v.x + h, v.y + h), colour(v));
  }
  // Side view, seen from -y: far (large y) first.
  std::sort(voxels.begin(), voxels.end(), [](const Voxel& a, const Voxel& b) { return a.y > b.y; });
  for (const Voxel& v : voxels) {
    if (!v.occupied) continue;
    const double h = v.size / 2;
    fill(side_px(v.x - h, v.z - h), side_px(v.x + h, v.z + h), colour(v));
  }
  auto polyline = [&](const std::vector<Eigen::Vector3d>& pts, const cv::Scalar& c) {
    for (size_t i = 1; i < pts.size(); ++i) {
      cv::line(img, top_px(pts[i - 1].x(), pts[i - 1].y()), top_px(pts[i].x(), pts[i].y()), c, 2, cv::LINE_AA);
      cv::line(img, side_px(pts[i - 1].x(), pts[i - 1].z()), side_px(pts[i].x(), pts[i].z()), c, 2, cv::LINE_AA);
    }
    if (!pts.empty()) {
      cv::circle(img, top_px(pts.front().x(), pts.front().y()), 5, c, cv::FILLED);
      cv::circle(img, side_px(pts.front().x(), pts.front().z()), 5, c, cv::FILLED);
    }
  };
  polyline(overlays.trajectory, cv::Scalar(0, 0, 220));
  polyline(overlays.path, cv::Scalar(0, 160, 0));
  const cv::Scalar text(40, 40, 40);
  char buf[160];
  std::snprintf(buf, sizeof(buf), "top view (x right, y up), %.2f m voxels, grid 1 m", tree.getResolution());
  cv::putText(img, buf, cv::Point(margin, top_y0 - 12), cv::FONT_HERSHEY_SIMPLEX, 0.5, text, 1, cv::LINE_AA);
  std::snprintf(buf, sizeof(buf), "side view (x right, z up); colour = height %.1f .. %.1f m", z_lo, z_hi);
  cv::putText(img, buf, cv::Point(margin, side_y0 - 12), cv::FONT_HERSHEY_SIMPLEX, 0.5, text, 1, cv::LINE_AA);
  return img;
}

}  // namespace kestrel::octomap_mapper
