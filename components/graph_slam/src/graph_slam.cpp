#include "kestrel/graph_slam/graph_slam.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <unordered_map>

#include "graph_slam_impl.h"
#include "kestrel/common/error.h"
#include "kestrel/common/log.h"

namespace kestrel::graph_slam {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

Matrix6d diagonal_information(double sigma_t, double sigma_r) {
  Matrix6d cov = Matrix6d::Zero();
  cov.diagonal() << sigma_t * sigma_t, sigma_t * sigma_t, sigma_t * sigma_t, sigma_r * sigma_r, sigma_r * sigma_r,
      sigma_r * sigma_r;
  return information_from_covariance(cov);
}

void validate(const Keyframe& kf) {
  if (!kf.T_odom_base.matrix().allFinite()) throw InputError("keyframe", "T_odom_base", "pose is not finite");
  if (!std::isfinite(kf.stamp)) throw InputError("keyframe", "stamp", "stamp is not finite");
  if (!kf.covariance.allFinite()) throw InputError("keyframe", "covariance", "covariance is not finite");
  const Eigen::Matrix3d R = kf.T_odom_base.linear();
  if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-3)
    throw InputError("keyframe", "T_odom_base", "rotation is not orthonormal");
  const size_t n = kf.keypoints.size();
  if (!kf.descriptors.empty() && static_cast<size_t>(kf.descriptors.rows) != n)
    throw InputError("keyframe", "descriptors", "row count differs from keypoint count");
  if (kf.descriptors.empty() && n > 0) throw InputError("keyframe", "descriptors", "keypoints without descriptors");
  if (!kf.descriptors.empty() && kf.descriptors.type() != CV_32F && kf.descriptors.type() != CV_8U)
    throw InputError("keyframe", "descriptors", "type must be CV_32F or CV_8U");
  if (kf.points_camera.size() != n) throw InputError("keyframe", "points_camera", "size differs from keypoint count");
  if (!kf.descriptors.empty() && kf.descriptors.type() == CV_32F && !cv::checkRange(kf.descriptors))
    throw InputError("keyframe", "descriptors", "NaN/Inf in descriptors");
}

// Word -> feature index for words that occur exactly once in the signature.
std::unordered_map<int, int> unique_words(const std::vector<int>& word_ids) {
  std::unordered_map<int, int> first;
  std::unordered_map<int, int> count;
  for (size_t i = 0; i < word_ids.size(); ++i) {
    if (word_ids[i] < 0) continue;
    if (++count[word_ids[i]] == 1) first[word_ids[i]] = static_cast<int>(i);
  }
  std::unordered_map<int, int> out;
  for (const auto& [w, c] : count)
    if (c == 1) out[w] = first[w];
  return out;
}

Eigen::Isometry3d from_rt(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  cv::Matx33d R;
  cv::Rodrigues(rvec, R);
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) T.linear()(r, c) = R(r, c);
    T.translation()(r) = tvec[r];
  }
  return T;
}


// Covariance over (x, y, z, rotX, rotY, rotZ) of the base-frame loop transform from the PnP
// solution: sigma^2 (J^T J)^-1 in (rvec, tvec) space, with sigma^2 the inlier residual variance
// (floored at `min_px`), propagated through the frame change by numeric differentiation.
Matrix6d pnp_covariance(const std::vector<cv::Point3f>& object, const std::vector<cv::Point2f>& image,
                        const cv::Matx33d& K, const cv::Vec3d& rvec, const cv::Vec3d& tvec,
                        const Eigen::Isometry3d& T_bc, double min_px) {
  std::vector<cv::Point2f> projected;
  cv::Mat jac;
  cv::projectPoints(object, rvec, tvec, K, cv::noArray(), projected, jac);
  double sse = 0;
  for (size_t i = 0; i < image.size(); ++i) {
    const cv::Point2f d = projected[i] - image[i];
    sse += d.x * d.x + d.y * d.y;
  }
  const double dof = std::max(1.0, 2.0 * image.size() - 6.0);
  const double var = std::max(sse / dof, min_px * min_px);
  Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
  for (int r = 0; r < jac.rows; ++r) {
    Eigen::Matrix<double, 1, 6> row;
    for (int k = 0; k < 6; ++k) row(k) = jac.at<double>(r, k);
    JtJ += row.transpose() * row;
  }
  const Matrix6d cov_rt = var * JtJ.ldlt().solve(Matrix6d::Identity());
  auto base_loop = [&](const cv::Vec3d& rv, const cv::Vec3d& tv) {
    return Eigen::Isometry3d(T_bc * from_rt(rv, tv).inverse() * T_bc.inverse());
  };
  const Eigen::Isometry3d nominal = base_loop(rvec, tvec);
  Matrix6d F;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    cv::Vec3d rv = rvec, tv = tvec;
    (k < 3 ? rv[k] : tv[k - 3]) += h;
    F.col(k) = box_minus(nominal, base_loop(rv, tv)) / h;
  }
  Matrix6d cov = F * cov_rt * F.transpose();
  return 0.5 * (cov + cov.transpose());
}

// The PnP transform must agree with where the graph already puts the candidate relative to the
// query (loop_consistency.h). Fills the event's gate fields and, on failure, its reason.
bool passes_consistency_gate(const PoseGraph& graph, const ConsistencyGateOptions& options,
                             RelativePoseUncertainty& uncertainty, LoopClosureEvent& ev,
                             const Matrix6d& loop_covariance) {
  const ConsistencyCheck c = check_loop_consistency(graph, ev.candidate_node, ev.query_node, ev.T_candidate_query,
                                                    loop_covariance, options, uncertainty);
  if (!c.applicable) return true;  // not connected (first loop to a loaded map): nothing to compare with
  ev.consistency_chi2 = c.chi2;
  ev.consistency_path_edges = c.path.edges;
  ev.prediction_sigma_m = std::sqrt(c.path.covariance.topLeftCorner<3, 3>().trace());
  if (c.consistent) return true;
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "inconsistent with the graph (chi2 %.1f > %.2f; %.2f m / %.1f deg from the prediction, "
                "prediction sigma %.2f m over %d edges, %.0f m of odometry)",
                c.chi2, options.chi2_threshold, c.error.head<3>().norm(),
                c.error.tail<3>().norm() * 180.0 / M_PI, ev.prediction_sigma_m, c.path.edges,
                c.path.odometry_length_m);
  ev.reason = buf;
  return false;
}

}  // namespace

Eigen::Isometry3d default_base_to_camera() {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  // Columns: camera x (right) = -body y, camera y (down) = -body z, camera z (forward) = body x.
  T.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  return T;
}

GraphSlam::GraphSlam(GraphSlamOptions options) : impl_(std::make_unique<Impl>(std::move(options))) {
  const auto& o = impl_->options;
  if (o.min_features_lo < 0 || o.min_features_hi < o.min_features_lo)
    throw std::invalid_argument("min_features_lo/hi must satisfy 0 <= lo <= hi");
  if (!(o.camera.fx > 0 && o.camera.fy > 0)) throw std::invalid_argument("camera focal lengths must be > 0");
}
GraphSlam::~GraphSlam() = default;
GraphSlam::GraphSlam(GraphSlam&&) noexcept = default;
GraphSlam& GraphSlam::operator=(GraphSlam&&) noexcept = default;

size_t GraphSlam::num_nodes() const { return impl_->nodes.size(); }
size_t GraphSlam::num_signatures() const { return impl_->signature_node.size(); }
const Node& GraphSlam::node(int index) const { return impl_->nodes.at(index); }
const PoseGraph& GraphSlam::graph() const { return impl_->graph; }
std::vector<Eigen::Isometry3d> GraphSlam::poses() const { return impl_->graph.poses(); }
Eigen::Isometry3d GraphSlam::T_map_odom() const { return impl_->T_map_odom; }
bool GraphSlam::localized() const { return impl_->localized; }
const std::vector<LoopClosureEvent>& GraphSlam::loop_events() const { return impl_->events; }

LoopCounts GraphSlam::loop_counts() const {
  LoopCounts c;
  for (const auto& e : impl_->events) {
    ++c.hypotheses;
    switch (e.outcome) {
      case LoopOutcome::kRejectedByGeometry: ++c.rejected_by_geometry; break;
      case LoopOutcome::kRejectedByConsistency: ++c.rejected_by_consistency; break;
      case LoopOutcome::kAccepted: ++c.accepted; break;
      case LoopOutcome::kSwitchedOff: ++c.switched_off; break;
    }
  }
  return c;
}

const char* to_string(LoopOutcome outcome) {
  switch (outcome) {
    case LoopOutcome::kRejectedByGeometry: return "rejected_by_geometry";
    case LoopOutcome::kRejectedByConsistency: return "rejected_by_consistency";
    case LoopOutcome::kAccepted: return "accepted";
    case LoopOutcome::kSwitchedOff: return "switched_off";
  }
  return "unknown";
}
const std::vector<NodeStatistics>& GraphSlam::statistics() const { return impl_->stats; }
const IncrementalVocabulary& GraphSlam::vocabulary() const { return impl_->vocabulary; }
const GraphSlamOptions& GraphSlam::options() const { return impl_->options; }

size_t GraphSlam::memory_bytes() const {
  size_t bytes = impl_->vocabulary.memory_bytes() + impl_->index.memory_bytes();
  for (const auto& n : impl_->nodes)
    bytes += sizeof(Node) + n.word_ids.capacity() * sizeof(int) + n.keypoints.capacity() * sizeof(cv::Point2f) +
             n.points_camera.capacity() * sizeof(cv::Point3f) + n.descriptors.total() * n.descriptors.elemSize();
  bytes += impl_->graph.num_nodes() * (sizeof(Eigen::Isometry3d) + 1) + impl_->graph.num_edges() * sizeof(PoseGraphEdge);
  bytes += impl_->stats.capacity() * sizeof(NodeStatistics);
  return bytes;
}

OptimizationSummary GraphSlam::optimize() {
  auto& s = *impl_;
  const OptimizationSummary summary = s.graph.optimize(s.options.optimizer);
  if (summary.loops_switched_off > 0) {
    for (auto& ev : s.events) {
      if (ev.outcome != LoopOutcome::kAccepted || ev.edge < 0 || s.graph.edges()[ev.edge].active) continue;
      ev.accepted = false;
      ev.outcome = LoopOutcome::kSwitchedOff;
      ev.reason = "switched off by the pose-graph consistency check";
    }
  }
  if (s.last_node_in_session >= 0 && s.localized) {
    const Node& last = s.nodes[s.last_node_in_session];
    s.T_map_odom = s.graph.pose(s.last_node_in_session) * last.T_odom_base.inverse();
  }
  return summary;
}

SlamOutput GraphSlam::process(const Keyframe& kf) {
  validate(kf);
  const size_t cap = impl_->options.max_node_features;
  if (cap == 0 || kf.keypoints.size() <= cap) return process_validated(kf);
  std::vector<int> rows(kf.keypoints.size());
  std::iota(rows.begin(), rows.end(), 0);
  // Stable: equal responses keep the detector's order, so a run is reproducible.
  std::stable_sort(rows.begin(), rows.end(),
                   [&](int a, int b) { return kf.keypoints[a].response > kf.keypoints[b].response; });
  rows.resize(cap);
  std::sort(rows.begin(), rows.end());
  Keyframe strongest = kf;
  strongest.keypoints.clear();
  strongest.points_camera.clear();
  strongest.descriptors = cv::Mat(static_cast<int>(cap), kf.descriptors.cols, kf.descriptors.type());
  for (size_t i = 0; i < cap; ++i) {
    strongest.keypoints.push_back(kf.keypoints[rows[i]]);
    strongest.points_camera.push_back(kf.points_camera[rows[i]]);
    kf.descriptors.row(rows[i]).copyTo(strongest.descriptors.row(static_cast<int>(i)));
  }
  return process_validated(strongest);
}

SlamOutput GraphSlam::process_validated(const Keyframe& kf) {
  auto& s = *impl_;
  const auto t_start = Clock::now();
  SlamOutput out;

  // 1. Node and odometry edge.
  Node node;
  node.frame_id = kf.id;
  node.stamp = kf.stamp;
  node.session = s.session;
  node.T_odom_base = kf.T_odom_base;
  node.keypoints.reserve(kf.keypoints.size());
  for (const auto& k : kf.keypoints) node.keypoints.push_back(k.pt);
  node.points_camera = kf.points_camera;
  const int index = s.graph.add_node(s.T_map_odom * kf.T_odom_base);
  if (s.last_node_in_session >= 0) {
    PoseGraphEdge e;
    e.from = s.last_node_in_session;
    e.to = index;
    e.T_from_to = s.nodes[s.last_node_in_session].T_odom_base.inverse() * kf.T_odom_base;
    try {
      e.information = kf.covariance.isZero(0)
                          ? diagonal_information(s.options.odom_sigma_translation, s.options.odom_sigma_rotation)
                          : information_from_covariance(kf.covariance);
    } catch (const std::invalid_argument& err) {
      throw InputError("keyframe", "covariance", err.what());
    }
    e.type = EdgeType::kOdometry;
    s.graph.add_edge(e);
  } else if (index > 0) {
    s.graph.set_fixed(index, false);
  }
  s.last_node_in_session = index;

  // 2. Signature: adaptive feature threshold, quantisation, term vector.
  NodeStatistics st;
  st.node = index;
  st.stamp = kf.stamp;
  st.features = static_cast<int>(kf.keypoints.size());
  st.keypoint_ms = kf.keypoint_ms;
  st.descriptor_ms = kf.descriptor_ms;
  s.recent_feature_counts.push_back(st.features);
  if (s.recent_feature_counts.size() > 50) s.recent_feature_counts.erase(s.recent_feature_counts.begin());
  std::vector<int> sorted = s.recent_feature_counts;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const int threshold = std::clamp(static_cast<int>(s.options.adaptive_fraction * sorted[sorted.size() / 2]),
                                   s.options.min_features_lo, s.options.min_features_hi);
  const auto t_sig = Clock::now();
  std::optional<LoopFilterResult> filter_result;
  std::vector<int> nearest_words;  // per feature, ratio test or not: pairs features for verification
  if (st.features >= threshold) {
    try {
      node.word_ids = s.vocabulary.quantize(kf.descriptors, true, &nearest_words);
    } catch (const std::invalid_argument& err) {
      throw InputError("keyframe", "descriptors", err.what());
    }
    const TermVector terms = make_term_vector(node.word_ids);
    st.signature_ms = ms_since(t_sig);
    const auto t_loop = Clock::now();
    const std::vector<double> sim = s.index.score(terms, s.index.size());
    filter_result = s.filter.update(sim, s.locked_signatures);
    node.signature = static_cast<int>(s.signature_node.size());
    s.index.add(node.signature, terms);
    s.signature_node.push_back(index);
    st.loop_closure_ms = ms_since(t_loop);
    st.in_dictionary = true;
  } else {
    st.signature_ms = ms_since(t_sig);
  }
  if (s.options.keep_descriptors) node.descriptors = kf.descriptors.clone();
  s.nodes.push_back(std::move(node));
  const Node& cur = s.nodes.back();

  // 3. Geometric verification of the best hypothesis.
  if (filter_result && filter_result->best >= 0) {
    st.loop_candidate = s.signature_node[filter_result->best];
    st.posterior = filter_result->best_posterior;
  }
  if (filter_result && filter_result->accepted) {
    const auto t_verify = Clock::now();
    LoopClosureEvent ev;
    Matrix6d loop_covariance = Matrix6d::Zero();
    ev.query_node = index;
    ev.candidate_node = s.signature_node[filter_result->best];
    ev.posterior = filter_result->best_posterior;
    const Node& old = s.nodes[ev.candidate_node];
    const auto old_words = unique_words(old.word_ids);
    // The query's features are paired by their nearest earlier word, not by their own word: a
    // feature seen again that failed the ratio test founded a new word no old node holds
    // (loop_course's final leg: 0-14 shared words over 30 true hypotheses).
    const auto cur_words = unique_words(nearest_words);
    std::vector<cv::Point3f> object;
    std::vector<cv::Point2f> image;
    for (const auto& [w, i_cur] : cur_words) {
      auto it = old_words.find(w);
      if (it == old_words.end()) continue;
      const cv::Point3f& X = old.points_camera[it->second];
      if (!std::isfinite(X.x) || !std::isfinite(X.y) || !std::isfinite(X.z) || X.z <= 0.05f ||
          X.z > s.options.verifier.max_depth_m)
        continue;
      object.push_back(X);
      image.push_back(cur.keypoints[i_cur]);
    }
    ev.correspondences = static_cast<int>(object.size());
    if (ev.correspondences < s.options.verifier.min_correspondences) {
      ev.reason = "too few shared words with depth (" + std::to_string(ev.correspondences) + ")";
    } else {
      const cv::Matx33d K(s.options.camera.fx, 0, s.options.camera.cx, 0, s.options.camera.fy, s.options.camera.cy, 0,
                          0, 1);
      cv::Mat rvec, tvec;
      std::vector<int> inliers;
      cv::setRNGSeed(static_cast<int>(index) + 17);
      const bool ok = cv::solvePnPRansac(object, image, K, cv::noArray(), rvec, tvec, false,
                                         s.options.verifier.ransac_iterations, s.options.verifier.reprojection_px,
                                         0.99, inliers, cv::SOLVEPNP_EPNP);
      ev.inliers = static_cast<int>(inliers.size());
      if (!ok) {
        ev.reason = "PnP RANSAC found no model";
      } else if (ev.inliers < s.options.verifier.min_inliers) {
        ev.reason = "too few PnP inliers (" + std::to_string(ev.inliers) + " < " +
                    std::to_string(s.options.verifier.min_inliers) + ")";
      } else {
        // Refine on the inliers only.
        std::vector<cv::Point3f> obj_in;
        std::vector<cv::Point2f> img_in;
        for (int i : inliers) {
          obj_in.push_back(object[i]);
          img_in.push_back(image[i]);
        }
        cv::solvePnP(obj_in, img_in, K, cv::noArray(), rvec, tvec, true, cv::SOLVEPNP_ITERATIVE);
        const cv::Vec3d rv(rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2));
        const cv::Vec3d tv(tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2));
        const Eigen::Isometry3d T_cur_old = from_rt(rv, tv);  // camera frames: X_cur = T * X_old
        loop_covariance = pnp_covariance(obj_in, img_in, K, rv, tv, s.options.T_base_camera,
                                         s.options.verifier.min_pixel_sigma);
        loop_covariance *= s.options.verifier.covariance_scale;
        for (int k = 0; k < 3; ++k) {
          loop_covariance(k, k) += std::pow(s.options.loop_sigma_translation, 2);
          loop_covariance(k + 3, k + 3) += std::pow(s.options.loop_sigma_rotation, 2);
        }
        const Eigen::Isometry3d& T_bc = s.options.T_base_camera;
        ev.T_candidate_query = T_bc * T_cur_old.inverse() * T_bc.inverse();
        if (!ev.T_candidate_query.matrix().allFinite()) {
          ev.reason = "PnP pose is not finite";
        } else if (s.options.consistency.enabled &&
                   !passes_consistency_gate(s.graph, s.options.consistency, s.uncertainty, ev, loop_covariance)) {
          ev.outcome = LoopOutcome::kRejectedByConsistency;
        } else {
          ev.accepted = true;
          ev.outcome = LoopOutcome::kAccepted;
          ev.reason = "accepted";
        }
      }
    }
    st.loop_closure_ms += ms_since(t_verify);
    if (ev.accepted) {
      PoseGraphEdge e;
      e.from = ev.candidate_node;
      e.to = index;
      e.T_from_to = ev.T_candidate_query;
      e.information = information_from_covariance(loop_covariance);
      e.type = EdgeType::kLoop;
      if (!s.localized && s.nodes[ev.candidate_node].session != s.session) {
        // Relocalisation: the new session's odom frame is placed by this loop.
        const Eigen::Isometry3d T_map_cur = s.graph.pose(ev.candidate_node) * ev.T_candidate_query;
        s.T_map_odom = T_map_cur * cur.T_odom_base.inverse();
        for (size_t i = 0; i < s.nodes.size(); ++i)
          if (s.nodes[i].session == s.session)
            s.graph.set_pose(static_cast<int>(i), s.T_map_odom * s.nodes[i].T_odom_base);
        s.localized = true;
        KLOG_INFO("graph_slam", "relocalised node " << index << " against map node " << ev.candidate_node);
      }
      s.graph.add_edge(e);
      ev.edge = static_cast<int>(s.graph.num_edges()) - 1;
      if (s.options.optimize_on_loop) {
        const auto t_opt = Clock::now();
        const OptimizationSummary sum = optimize();
        st.optimization_ms = ms_since(t_opt);
        out.optimized = true;
        // The back end's chi2 gate may have switched the new loop off (earlier ones are
        // updated by optimize()).
        if (!s.graph.edges().back().active) {
          ev.accepted = false;
          ev.outcome = LoopOutcome::kSwitchedOff;
          ev.reason = "switched off by the pose-graph consistency check";
        }
        (void)sum;
      }
      st.loop_accepted = ev.accepted;
      KLOG_INFO("graph_slam", "loop " << ev.candidate_node << " -> " << index << " p=" << ev.posterior
                                      << " inliers=" << ev.inliers << " " << ev.reason);
    } else {
      KLOG_INFO("graph_slam", "loop hypothesis " << ev.candidate_node << " -> " << index << " rejected: "
                                                 << ev.reason);
    }
    st.loop_outcome = static_cast<int>(ev.outcome);
    out.loop = ev;
    s.events.push_back(ev);
  }
  st.vocabulary_size = s.vocabulary.size();
  st.total_ms = st.keypoint_ms + st.descriptor_ms + ms_since(t_start);
  out.node = index;
  out.in_dictionary = st.in_dictionary;
  out.localized = s.localized;
  out.T_map_odom = s.T_map_odom;
  out.T_map_base = s.graph.pose(index);
  out.stats = st;
  s.stats.push_back(st);
  return out;
}

}  // namespace kestrel::graph_slam
