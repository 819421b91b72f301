// Persistence: the real FR-079 map loads and round-trips bit-exactly; .bt <-> .ot; atomic saves;
// corrupt files are InputErrors naming the file.
#include "kestrel/octomap_mapper/map_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "kestrel/common/error.h"
#include "kestrel/octomap_mapper/fast_integrator.h"
#include "kestrel/octomap_mapper/mapper.h"
#include "test_util.h"

namespace kestrel::octomap_mapper {
namespace {

namespace fs = std::filesystem;
const char* kRealMap = "../shared/data/octomap/geb079.bt";

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("kestrel_map_test_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

TEST(MapIo, RealMapLoadsAndRoundTripsBitExactly) {
  if (!fs::exists(kRealMap)) GTEST_SKIP() << kRealMap << " not present";
  auto tree = load_map(kRealMap);
  EXPECT_DOUBLE_EQ(tree->getResolution(), 0.08);
  const auto info = map_info(*tree);
  EXPECT_GT(info["occupied_leaves"].get<size_t>(), 10000u);
  const auto span_x = info["bounds_max"][0].get<double>() - info["bounds_min"][0].get<double>();
  EXPECT_GT(span_x, 20.0);  // the corridor is about 39 m long
  TempDir dir;
  save_map(*tree, dir.file("copy.bt"));
  EXPECT_EQ(read_file(dir.file("copy.bt")), read_file(kRealMap));  // byte-identical file
  auto again = load_map(dir.file("copy.bt"));
  std::string why;
  EXPECT_TRUE(trees_identical(*tree, *again, &why)) << why;
  // .bt -> .ot -> .bt keeps every leaf
  save_map(*tree, dir.file("full.ot"));
  auto full = load_map(dir.file("full.ot"));
  EXPECT_TRUE(trees_identical(*tree, *full, &why)) << why;
  save_map(*full, dir.file("back.bt"));
  EXPECT_EQ(read_file(dir.file("back.bt")), read_file(kRealMap));
  for (const auto& e : fs::directory_iterator(dir.path))
    EXPECT_EQ(e.path().string().find(".tmp."), std::string::npos) << "leftover temp file " << e.path();
}

TEST(MapIo, FullFormatKeepsLogOdds) {
  auto tree = testing::make_tree();
  std::mt19937 rng(5);
  FastIntegrator integrator;
  integrator.insert(*tree, testing::random_cloud(rng, octomap::point3d(0, 0, 1), 3000, 5.0), octomap::point3d(0, 0, 1));
  TempDir dir;
  save_map(*tree, dir.file("m.ot"));
  auto back = load_map(dir.file("m.ot"));
  std::string why;
  EXPECT_TRUE(trees_identical(*tree, *back, &why)) << why;
}

TEST(MapIo, CorruptFilesAreInputErrors) {
  TempDir dir;
  EXPECT_THROW(load_map(dir.file("missing.bt")), InputError);
  EXPECT_THROW(load_map(dir.file("map.png")), InputError);
  {
    std::ofstream(dir.file("garbage.bt")) << "hello world\n";
  }
  EXPECT_THROW(load_map(dir.file("garbage.bt")), InputError);
  {
    // A full map cut inside its node data: OctoMap alone would read child bits past the end.
    auto tree = testing::make_tree();
    tree->updateNode(octomap::point3d(1.0f, 2.0f, 0.5f), true);
    save_map(*tree, dir.file("whole.ot"));
    const std::string whole = read_file(dir.file("whole.ot"));
    std::ofstream(dir.file("cut.ot"), std::ios::binary) << whole.substr(0, whole.size() - 3);
  }
  EXPECT_NO_THROW(load_map(dir.file("whole.ot")));
  try {
    load_map(dir.file("cut.ot"));
    FAIL() << "cut .ot accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cut.ot"), std::string::npos) << e.what();
  }
  if (fs::exists(kRealMap)) {
    const std::string bytes = read_file(kRealMap);
    {
      std::ofstream out(dir.file("truncated.bt"), std::ios::binary);
      out << bytes.substr(0, bytes.size() / 2);
    }
    try {
      load_map(dir.file("truncated.bt"));
      FAIL() << "truncated map accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("truncated.bt"), std::string::npos);
    }
    {
      std::ofstream out(dir.file("header_only.bt"), std::ios::binary);
      out << bytes.substr(0, bytes.find("data\n"));
    }
    EXPECT_THROW(load_map(dir.file("header_only.bt")), InputError);
  }
}

TEST(MapIo, AutosaveAndRestartContinueTheMap) {
  TempDir dir;
  MapperOptions o;
  o.autosave_path = dir.file("auto.ot");
  o.autosave_period_s = 1e-6;
  o.load_path = o.autosave_path;  // restart continues from the autosave
  const SyntheticScene scene = SyntheticScene::room();
  PinholeCamera cam;
  cam.stride = 8;
  const auto poses = testing::room_trajectory(3);
  std::unique_ptr<octomap::OcTree> saved;
  {
    Mapper m(o);  // file absent: starts empty
    EXPECT_EQ(m.tree().size(), 0u);
    for (int i = 0; i < 2; ++i) {
      const auto f = scene.render(cam, poses[i]);
      m.insert(f.points, f.free_rays, poses[i]);
    }
    ASSERT_TRUE(fs::exists(o.autosave_path));
    saved = std::make_unique<octomap::OcTree>(m.tree());
  }
  Mapper restarted(o);
  std::string why;
  ASSERT_TRUE(trees_identical(*saved, restarted.tree(), &why)) << why;
  // Hit counts are not saved: every occupied voxel of the loaded map gets the fewest hit updates
  // that explain its log-odds (so dynamic clearing keeps treating the loaded structure as seen).
  size_t occupied_voxels = 0;
  for (auto it = saved->begin_leafs(); it != saved->end_leafs(); ++it) {
    if (!saved->isNodeOccupied(*it)) continue;
    occupied_voxels += size_t{1} << (3 * (16 - it.getDepth()));
    if (it.getDepth() == 16) {
      const unsigned expected = static_cast<unsigned>(std::ceil(it->getLogOdds() / saved->getProbHitLog() - 1e-4));
      ASSERT_EQ(restarted.hit_history().count(morton_code(it.getKey())), expected);
    }
  }
  ASSERT_GT(occupied_voxels, 0u);
  EXPECT_EQ(restarted.hit_history().size(), occupied_voxels);
  const auto f = scene.render(cam, poses[2]);
  restarted.insert(f.points, f.free_rays, poses[2]);
  EXPECT_GT(restarted.tree().size(), saved->size());
  restarted.clear();
  EXPECT_EQ(restarted.hit_history().size(), 0u);
  MapperOptions wrong = o;
  wrong.resolution = 0.2;
  EXPECT_THROW(Mapper bad(wrong), InputError);
}

}  // namespace
}  // namespace kestrel::octomap_mapper
