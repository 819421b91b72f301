// Mapper: identical to OctoMap with dynamic clearing off, re-integration after pose correction,
// moving-object clearing with a textureless wall, ground filter, scoring against ground truth.
#include "kestrel/octomap_mapper/mapper.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "kestrel/common/error.h"
#include "kestrel/common/parameters.h"
#include "kestrel/octomap_mapper/map_evaluation.h"
#include "test_util.h"

namespace kestrel::octomap_mapper {
namespace {

MapperOptions exact() {
  MapperOptions o;
  o.dynamic_clear_log_odds = 0.0;
  return o;
}

TEST(Mapper, MatchesOctoMapInsertPointCloud) {
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 3;
  cam.disparity_sigma = 0.2;
  Mapper mapper(exact());
  auto reference = testing::make_tree();
  const auto poses = testing::room_trajectory(4);
  for (size_t i = 0; i < poses.size(); ++i) {
    const DepthFrame f = scene.render(cam, poses[i], 11 + i);
    mapper.insert(f.points, f.free_rays, poses[i]);
    testing::octomap_insert(*reference, testing::frame_in_map(f, poses[i], 7.0), 7.0);
    std::string why;
    ASSERT_TRUE(trees_identical(*reference, mapper.tree(), &why)) << "frame " << i << ": " << why;
  }
}

TEST(Mapper, RebuildAfterPoseCorrectionEqualsInsertingAtCorrectedPoses) {
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 4;
  const auto truth = testing::room_trajectory(6);
  std::vector<DepthFrame> frames;
  for (size_t i = 0; i < truth.size(); ++i) frames.push_back(scene.render(cam, truth[i], 30 + i));
  // Odometry drifts: 4 cm and 1 degree of yaw per frame.
  std::vector<Eigen::Isometry3d> drifted;
  for (size_t i = 0; i < truth.size(); ++i) {
    Eigen::Isometry3d err = Eigen::Isometry3d::Identity();
    err.translation() = Eigen::Vector3d(0.04 * i, -0.02 * i, 0.0);
    err.linear() = Eigen::AngleAxisd(0.0175 * i, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    drifted.push_back(err * truth[i]);
  }
  Mapper mapper;
  for (size_t i = 0; i < 5; ++i) mapper.insert(frames[i].points, frames[i].free_rays, drifted[i], int64_t(i));
  std::map<int64_t, Eigen::Isometry3d> corrected;
  for (size_t i = 0; i < 5; ++i) corrected[int64_t(i)] = truth[i];
  // Keyframe 0 has no drift, so 4 of the 5 moved (and trigger the rebuild).
  EXPECT_EQ(mapper.update_poses(corrected), 4u);
  // A keyframe arriving while the rebuild runs is replayed onto the rebuilt map.
  const InsertResult during = mapper.insert(frames[5].points, frames[5].free_rays, truth[5], 5);
  std::optional<OctreeDelta> reset = mapper.wait_for_rebuild();
  if (!reset) {
    // The rebuild finished before that insert and was swapped in by it.
    EXPECT_TRUE(during.rebuilt);
    EXPECT_TRUE(during.delta.requires_snapshot);
  } else {
    EXPECT_TRUE(reset->requires_snapshot);
  }
  Mapper direct;
  for (size_t i = 0; i < 6; ++i) direct.insert(frames[i].points, frames[i].free_rays, truth[i], int64_t(i));
  std::string why;
  // Same keyframes at the same poses in the same order -> the same tree.
  if (!during.rebuilt) {
    ASSERT_TRUE(trees_identical(direct.tree(), mapper.tree(), &why)) << why;
  } else {
    // Insert order was 0..4 (rebuild), then 5: identical as well.
    ASSERT_TRUE(trees_identical(direct.tree(), mapper.tree(), &why)) << why;
  }
  // And the drifted map was really different (walls doubled).
  Mapper drifted_map;
  for (size_t i = 0; i < 6; ++i) drifted_map.insert(frames[i].points, frames[i].free_rays, drifted[i]);
  EXPECT_FALSE(trees_identical(direct.tree(), drifted_map.tree(), &why));
  // "Walls don't double", against the scene's geometry: the drifted map holds walls displaced by up
  // to 20 cm / 5 degrees (false positives beyond one voxel), the re-integrated one does not.
  EvaluationBounds b;
  b.min = Eigen::Vector3d(-7.5, -5.5, -0.4);
  b.max = Eigen::Vector3d(7.5, 5.5, 3.0);
  auto score = [&](const octomap::OcTree& t) {
    return evaluate_map(t, [&](const Eigen::Vector3d& p) { return scene.occupied(p); }, b);
  };
  const MapScore rebuilt = score(mapper.tree()), doubled = score(drifted_map.tree());
  const size_t fp_rebuilt = rebuilt.predicted_occupied - rebuilt.true_positive;
  const size_t fp_doubled = doubled.predicted_occupied - doubled.true_positive;
  std::printf("voxels farther than one voxel from any wall: %zu of %zu after re-integration, %zu of %zu with "
              "drifted poses\n",
              fp_rebuilt, rebuilt.predicted_occupied, fp_doubled, doubled.predicted_occupied);
  EXPECT_GT(fp_doubled, 50u);
  EXPECT_LT(fp_rebuilt * 10, fp_doubled);
}

TEST(Mapper, UpdatePosesRebuildsOnlyWhenAKeyframeMovedMoreThanHalfAVoxel) {
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 8;
  const auto poses = testing::room_trajectory(3);
  Mapper mapper;  // 0.1 m, 7 m: threshold 0.05 m, i.e. 0.05 / 7 rad of rotation
  for (size_t i = 0; i < poses.size(); ++i) {
    const DepthFrame f = scene.render(cam, poses[i], 50 + i);
    mapper.insert(f.points, f.free_rays, poses[i], int64_t(i));
  }
  const uint64_t seq = mapper.sequence();
  auto shifted = [&](size_t i, double dx, double yaw) {
    Eigen::Isometry3d T = poses[i];
    T.translation().x() += dx;
    T.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix() * T.linear();
    return T;
  };
  auto expect_no_rebuild = [&](const std::map<int64_t, Eigen::Isometry3d>& update, const char* what) {
    const uint64_t before = mapper.sequence();
    EXPECT_EQ(mapper.update_poses(update), 0u) << what;
    EXPECT_FALSE(mapper.rebuild_running()) << what;
    EXPECT_FALSE(mapper.wait_for_rebuild().has_value()) << what;
    EXPECT_EQ(mapper.sequence(), before) << what;
  };
  // An optimisation that moved nothing, a 3 cm shift, a 0.3 degree turn (3.7 cm at 7 m), unknown ids.
  expect_no_rebuild({{0, poses[0]}, {1, poses[1]}, {2, poses[2]}}, "unchanged");
  expect_no_rebuild({{1, shifted(1, 0.03, 0.0)}}, "3 cm");
  expect_no_rebuild({{1, poses[1]}, {2, shifted(2, 0.0, 0.3 * M_PI / 180.0)}}, "0.3 deg");
  expect_no_rebuild({{7, shifted(0, 1.0, 0.0)}}, "unknown id");
  EXPECT_TRUE(mapper.keyframes().at(2).T_map_camera.isApprox(shifted(2, 0.0, 0.3 * M_PI / 180.0)));
  // Small corrections are measured against the pose the frame is mapped at, so they add up:
  // 3 cm + 3 cm = 6 cm > 5 cm rebuilds.
  expect_no_rebuild({{0, shifted(0, 0.03, 0.0)}}, "first 3 cm");
  EXPECT_EQ(mapper.update_poses({{0, shifted(0, 0.06, 0.0)}}), 1u);
  EXPECT_TRUE(mapper.wait_for_rebuild().has_value());
  EXPECT_EQ(mapper.sequence(), seq + 1);
  // The rebuild mapped every keyframe at its stored pose, including the small 0.3 degree turn.
  Mapper direct;
  for (size_t i = 0; i < poses.size(); ++i) {
    const DepthFrame f = scene.render(cam, poses[i], 50 + i);
    direct.insert(f.points, f.free_rays, mapper.keyframes().at(int64_t(i)).T_map_camera, int64_t(i));
  }
  std::string why;
  EXPECT_TRUE(trees_identical(direct.tree(), mapper.tree(), &why)) << why;
  // After the rebuild, the same poses again are no change; a 0.6 degree turn (7.3 cm at 7 m) is.
  expect_no_rebuild({{0, shifted(0, 0.06, 0.0)}}, "same as rebuilt");
  EXPECT_EQ(mapper.update_poses({{1, shifted(1, 0.0, 0.6 * M_PI / 180.0)}}), 1u);
  EXPECT_TRUE(mapper.wait_for_rebuild().has_value());
  // Threshold 0: any change rebuilds.
  MapperOptions eager;
  eager.rebuild_min_shift_voxels = 0.0;
  Mapper any(eager);
  const DepthFrame f = scene.render(cam, poses[0], 50);
  any.insert(f.points, f.free_rays, poses[0], 0);
  EXPECT_EQ(any.update_poses({{0, poses[0]}}), 0u);
  EXPECT_EQ(any.update_poses({{0, shifted(0, 0.001, 0.0)}}), 1u);
  any.wait_for_rebuild();
}

TEST(Mapper, MovingPersonInFrontOfTexturelessWallIsClearedWithinTwoUpdates) {
  // Camera looks along +x at a textureless wall 8 m away (beyond max range: no depth at all there).
  SyntheticScene empty;
  empty.boxes.push_back({{8.0, -5.0, 0.0}, {8.3, 5.0, 3.0}, false});
  SyntheticScene with_person = empty;
  with_person.cylinders.push_back({{3.0, 0.2}, 0.25, 0.0, 1.8, true});
  PinholeCamera cam;
  cam.stride = 4;
  const Eigen::Isometry3d pose = camera_pose_looking(Eigen::Vector3d(0, 0, 1.2), 0.0);
  auto person_voxels_occupied = [&](const octomap::OcTree& t) {
    size_t n = 0;
    for (auto it = t.begin_leafs(); it != t.end_leafs(); ++it) {
      const octomap::point3d c = it.getCoordinate();
      if (t.isNodeOccupied(*it) && std::hypot(c.x() - 3.0, c.y() - 0.2) < 0.5 && c.z() > 0.4 && c.z() < 1.8) ++n;
    }
    return n;
  };
  for (bool dynamic : {true, false}) {
    MapperOptions o;
    if (!dynamic) o.dynamic_clear_log_odds = 0.0;
    Mapper mapper(o);
    const DepthFrame seen = with_person.render(cam, pose);
    ASSERT_GT(seen.points.size(), 100u);
    for (int i = 0; i < 6; ++i) mapper.insert(seen.points, seen.free_rays, pose);  // person stands there
    ASSERT_GT(person_voxels_occupied(mapper.tree()), 20u);
    const DepthFrame gone = empty.render(cam, pose);
    EXPECT_TRUE(gone.points.empty());  // the wall gives no depth: free rays only
    for (int i = 0; i < 2; ++i) mapper.insert(gone.points, gone.free_rays, pose);
    if (dynamic)
      EXPECT_EQ(person_voxels_occupied(mapper.tree()), 0u);
    else
      EXPECT_GT(person_voxels_occupied(mapper.tree()), 0u);  // plain OctoMap needs many more frames
  }
}

TEST(Mapper, GroundFilterDropsLowPoints) {
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 4;
  const Eigen::Isometry3d pose = camera_pose_looking(Eigen::Vector3d(-4, 0, 1.2), 0.0, 0.4);
  const DepthFrame f = scene.render(cam, pose);
  MapperOptions o;
  o.ground_filter = true;
  o.ground_z = 0.05;
  Mapper filtered(o);
  Mapper plain;
  filtered.insert(f.points, f.free_rays, pose);
  plain.insert(f.points, f.free_rays, pose);
  auto low_occupied = [](const octomap::OcTree& t) {
    size_t n = 0;
    for (auto it = t.begin_leafs(); it != t.end_leafs(); ++it)
      if (t.isNodeOccupied(*it) && it.getZ() < 0.0) ++n;
    return n;
  };
  EXPECT_GT(low_occupied(plain.tree()), 100u);
  EXPECT_EQ(low_occupied(filtered.tree()), 0u);
}

TEST(Mapper, ScoresWellAgainstGroundTruth) {
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 2;
  cam.disparity_sigma = 0.1;  // about 8 cm depth noise at 7 m
  Mapper mapper;
  const auto poses = testing::room_trajectory(6);
  for (size_t i = 0; i < poses.size(); ++i) {
    const DepthFrame f = scene.render(cam, poses[i], 50 + i);
    mapper.insert(f.points, f.free_rays, poses[i]);
  }
  EvaluationBounds b;
  b.min = Eigen::Vector3d(-7.5, -5.5, -0.4);
  b.max = Eigen::Vector3d(7.5, 5.5, 3.0);
  const octomap::OcTree& t = mapper.tree();
  // Scored where the map knows something, except the textureless wall: its pixels are free rays,
  // which (by design, to clear moving objects in front of it) also carve through the wall itself.
  auto observed = [&](const Eigen::Vector3d& p) {
    return p.y() < 4.7 && t.search(p.x(), p.y(), p.z()) != nullptr;
  };
  const MapScore s = evaluate_map(
      t, [&](const Eigen::Vector3d& p) { return scene.occupied(p); }, b,
      observed);
  EXPECT_GT(s.predicted_occupied, 1000u);
  EXPECT_GT(s.precision, 0.95) << s.true_positive << "/" << s.predicted_occupied;
  EXPECT_GT(s.recall, 0.95) << s.recalled << "/" << s.gt_occupied;
  // A map shifted by 0.5 m scores badly: the metric can fail.
  const MapScore shifted = evaluate_map(
      t, [&](const Eigen::Vector3d& p) { return scene.occupied(p + Eigen::Vector3d(0.5, 0.5, 0.5)); }, b,
      observed);
  EXPECT_LT(shifted.precision, 0.5);
}

TEST(Mapper, BadInputIsRejected) {
  Mapper mapper;
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  EXPECT_THROW(mapper.insert({}, {}, bad), InputError);
  MapperOptions o;
  o.prob_hit = 0.3;
  EXPECT_THROW(Mapper m(o), InputError);
  o = MapperOptions();
  o.rebuild_min_shift_voxels = -1.0;
  EXPECT_THROW(Mapper m(o), InputError);
  o = MapperOptions();
  o.dynamic_clear_max_hits = 256;
  EXPECT_THROW(Mapper m(o), InputError);
  o = MapperOptions();
  o.dynamic_clear_floor_hits = 0;
  EXPECT_THROW(Mapper m(o), InputError);
  EXPECT_THROW(mapper.update_poses({{0, bad}}), InputError);
  // NaN points are dropped, not inserted.
  std::vector<Eigen::Vector3f> pts{Eigen::Vector3f(std::nanf(""), 0, 1), Eigen::Vector3f(0, 0, 2)};
  const InsertResult r = mapper.insert(pts, {}, Eigen::Isometry3d::Identity());
  EXPECT_EQ(r.stats.points, 1u);
  const Parameters p = Parameters::from_string("resolution: -1\n", "mapper.yaml");
  EXPECT_THROW(MapperOptions::from_parameters(p), InputError);
}

}  // namespace
}  // namespace kestrel::octomap_mapper
