// Private state of GraphSlam shared by graph_slam.cpp and map_io.cpp.
#pragma once

#include "kestrel/graph_slam/graph_slam.h"

namespace kestrel::graph_slam {

struct GraphSlam::Impl {
  GraphSlamOptions options;
  IncrementalVocabulary vocabulary;
  InvertedIndex index;
  LoopClosureFilter filter;
  PoseGraph graph;
  RelativePoseUncertainty uncertainty;  // edge covariance cache for the loop consistency gate
  std::vector<Node> nodes;
  std::vector<int> signature_node;  // signature -> node index
  std::vector<LoopClosureEvent> events;
  std::vector<NodeStatistics> stats;
  std::vector<int> recent_feature_counts;
  Eigen::Isometry3d T_map_odom = Eigen::Isometry3d::Identity();
  int session = 0;
  bool localized = true;
  size_t locked_signatures = 0;  // signatures of a loaded map: always hypotheses
  int last_node_in_session = -1;

  explicit Impl(GraphSlamOptions o)
      : options(std::move(o)), vocabulary(options.vocabulary), filter(options.filter) {}
};

}  // namespace kestrel::graph_slam
