// Bad input on writable copies of the real EuRoC excerpt: every case is an InputError naming
// the file and field, handled by the on_error policy, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <set>

#include "kestrel/datasets/euroc.h"
#include "test_util.h"

namespace kestrel::datasets {
namespace {

using testing::TempDir;
namespace fs = std::filesystem;

constexpr size_t kFrames = 5;

struct StreamRun {
  size_t delivered = 0;
  std::vector<int64_t> sequences;
  std::vector<int64_t> stamps;
  std::vector<cv::Mat> lefts;
  SourceStats stats;
  std::optional<InputError> error;
};

StreamRun run_all(const std::string& dir, ErrorPolicy policy) {
  EurocOptions o;
  o.on_error = policy;
  EurocSource source(dir, o);
  StreamRun r;
  while (auto s = source.next()) {
    ++r.delivered;
    r.sequences.push_back(s->sequence);
    r.stamps.push_back(s->t_ns);
    r.lefts.push_back(s->left.clone());
  }
  EXPECT_FALSE(source.next());
  r.stats = source.stats();
  r.error = source.error();
  return r;
}

class EurocBadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    KESTREL_REQUIRE_EUROC();
    testing::copy_euroc_subset(tmp_.path(), kFrames);
  }
  std::string image(const char* cam, size_t index) const { return testing::euroc_image(tmp_.path(), cam, index); }
  std::string yaml(const char* cam) const { return tmp_ / (std::string("mav0/") + cam + "/sensor.yaml"); }
  // data.csv of `cam` without its header: row i of the copy is rows()[i].
  std::vector<std::string> rows(const char* cam) const {
    auto lines = testing::read_lines(tmp_ / (std::string("mav0/") + cam + "/data.csv"));
    lines.erase(lines.begin());
    return lines;
  }
  void write_rows(const char* cam, const std::vector<std::string>& rows) {
    std::string text = "#timestamp [ns],filename\n";
    for (const auto& r : rows) text += r + "\n";
    testing::write_file(tmp_ / (std::string("mav0/") + cam + "/data.csv"), text);
  }
  void replace_in(const std::string& path, const std::string& pattern, const std::string& by) {
    const std::string text = testing::read_file(path);
    const std::string out = std::regex_replace(text, std::regex(pattern), by);
    ASSERT_NE(out, text) << "pattern " << pattern << " not found in " << path;
    testing::write_file(path, out);
  }
  // Expects both policies to behave: skip delivers the others, stop ends before the bad frame.
  void expect_frame_problem(size_t bad_index, const std::string& file_part, const std::string& field) {
    const StreamRun skip = run_all(tmp_.path(), ErrorPolicy::kSkip);
    EXPECT_EQ(skip.delivered, kFrames - 1);
    EXPECT_EQ(skip.stats.skipped, 1u);
    ASSERT_EQ(skip.stats.problems.size(), 1u);
    EXPECT_NE(skip.stats.problems[0].find(file_part), std::string::npos) << skip.stats.problems[0];
    EXPECT_NE(skip.stats.problems[0].find(field), std::string::npos) << skip.stats.problems[0];
    EXPECT_FALSE(skip.error);
    for (size_t i = 0; i < skip.sequences.size(); ++i) EXPECT_EQ(skip.sequences[i], static_cast<int64_t>(i));

    const StreamRun stop = run_all(tmp_.path(), ErrorPolicy::kStop);
    EXPECT_EQ(stop.delivered, bad_index);
    ASSERT_TRUE(stop.error);
    EXPECT_NE(stop.error->source().find(file_part), std::string::npos) << stop.error->what();
    EXPECT_EQ(stop.error->field(), field);
  }
  TempDir tmp_;
};

TEST_F(EurocBadInput, CleanCopyReadsEveryFrame) {
  const StreamRun r = run_all(tmp_.path(), ErrorPolicy::kStop);
  EXPECT_EQ(r.delivered, kFrames);
  EXPECT_FALSE(r.error);
}

TEST_F(EurocBadInput, TruncatedPng) {
  const std::string path = image("cam0", 2);
  const std::string bytes = testing::read_file(path);
  testing::write_file(path, bytes.substr(0, bytes.size() / 3));
  expect_frame_problem(2, path.substr(path.find("mav0")), "image");
}

TEST_F(EurocBadInput, CorruptPngHeader) {
  const std::string path = image("cam1", 1);
  std::string bytes = testing::read_file(path);
  for (size_t i = 0; i < 64; ++i) bytes[i] = static_cast<char>(0xA5 ^ i);
  testing::write_file(path, bytes);
  expect_frame_problem(1, path.substr(path.find("mav0")), "image");
}

TEST_F(EurocBadInput, EmptyImageFile) {
  const std::string path = image("cam0", 4);
  testing::write_file(path, "");
  expect_frame_problem(4, path.substr(path.find("mav0")), "image");
}

TEST_F(EurocBadInput, MissingImage) {
  const std::string path = image("cam0", 3);
  fs::remove(path);
  expect_frame_problem(3, path.substr(path.find("mav0")), "image");
  EurocSource source(tmp_.path());
  EXPECT_EQ(source.stats().missing_files, 1u);
  EXPECT_EQ(source.size_hint(), kFrames - 1);
}

TEST_F(EurocBadInput, ImageWithWrongResolution) {
  const std::string path = image("cam1", 2);
  cv::Mat small(100, 120, CV_8UC1, cv::Scalar(7));
  ASSERT_TRUE(cv::imwrite(path, small));
  expect_frame_problem(2, path.substr(path.find("mav0")), "resolution");
}

TEST_F(EurocBadInput, MissingDataCsvRowWhileTheImageExists) {
  const std::string csv = tmp_ / "mav0/cam1/data.csv";
  auto lines = testing::read_lines(csv);
  lines.erase(lines.begin() + 1 + 2);  // header + row index 2
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  testing::write_file(csv, text);
  expect_frame_problem(2, "cam1/data.csv", "row");
}

TEST_F(EurocBadInput, MalformedDataCsvRows) {
  const std::string csv = tmp_ / "mav0/cam0/data.csv";
  auto lines = testing::read_lines(csv);
  lines.insert(lines.begin() + 1 + 3, "12x34,foo.png");  // after row 2
  std::string text;
  for (const auto& l : lines) text += l + "\n";
  testing::write_file(csv, text);
  const StreamRun skip = run_all(tmp_.path(), ErrorPolicy::kSkip);
  EXPECT_EQ(skip.delivered, kFrames);
  ASSERT_EQ(skip.stats.problems.size(), 1u);
  EXPECT_NE(skip.stats.problems[0].find("cam0/data.csv:5: timestamp"), std::string::npos) << skip.stats.problems[0];
  const StreamRun stop = run_all(tmp_.path(), ErrorPolicy::kStop);
  EXPECT_EQ(stop.delivered, 3u);  // the rows before the bad line
  ASSERT_TRUE(stop.error);
  EXPECT_EQ(stop.error->line(), 5);
}

// A row written twice (the same stamp and image): a per-frame problem naming the file and line of
// the repeat; the first row is the frame, so skip delivers every frame once and stop ends there.
TEST_F(EurocBadInput, DuplicateTimeStampInDataCsv) {
  auto cam0 = rows("cam0");
  cam0.insert(cam0.begin() + 3, cam0[2]);  // file line 5 repeats line 4 (row 2)
  write_rows("cam0", cam0);
  const int64_t t2 = std::stoll(cam0[2].substr(0, cam0[2].find(',')));
  const StreamRun skip = run_all(tmp_.path(), ErrorPolicy::kSkip);
  EXPECT_EQ(skip.delivered, kFrames);
  ASSERT_EQ(skip.stats.problems.size(), 1u);
  EXPECT_NE(skip.stats.problems[0].find("cam0/data.csv:5: timestamp: duplicate time stamp " + std::to_string(t2)),
            std::string::npos)
      << skip.stats.problems[0];
  EXPECT_EQ(std::set<int64_t>(skip.stamps.begin(), skip.stamps.end()).size(), kFrames) << "a frame delivered twice";
  const StreamRun stop = run_all(tmp_.path(), ErrorPolicy::kStop);
  EXPECT_EQ(stop.delivered, 3u);  // rows 0..2, then the repeat
  ASSERT_TRUE(stop.error);
  EXPECT_NE(stop.error->source().find("cam0/data.csv"), std::string::npos) << stop.error->what();
  EXPECT_EQ(stop.error->field(), "timestamp");
  EXPECT_EQ(stop.error->line(), 5);
}

// Rows out of time order (rows 1 and 2 swapped in both cameras): the time stamp orders the
// frames, each stays paired with its own images, and a note names the file and line.
TEST_F(EurocBadInput, OutOfOrderTimeStampsInDataCsvAreDeliveredInTimeOrderWithANote) {
  const StreamRun clean = run_all(tmp_.path(), ErrorPolicy::kStop);
  ASSERT_EQ(clean.delivered, kFrames);
  for (const char* cam : {"cam0", "cam1"}) {
    auto r = rows(cam);
    std::swap(r[1], r[2]);
    write_rows(cam, r);
  }
  for (ErrorPolicy policy : {ErrorPolicy::kSkip, ErrorPolicy::kStop}) {
    const StreamRun run = run_all(tmp_.path(), policy);
    EXPECT_EQ(run.delivered, kFrames);
    EXPECT_FALSE(run.error);
    EXPECT_TRUE(run.stats.problems.empty());
    ASSERT_EQ(run.stamps, clean.stamps) << "frames not in time order";
    for (size_t i = 0; i < run.lefts.size(); ++i)
      EXPECT_EQ(cv::norm(run.lefts[i], clean.lefts[i], cv::NORM_INF), 0.0) << "frame " << i << " has another image";
    int notes = 0;
    for (const auto& n : run.stats.notes) {
      if (n.find("data.csv:4: timestamp") == std::string::npos) continue;
      EXPECT_NE(n.find("earlier than a row above it"), std::string::npos) << n;
      ++notes;
    }
    EXPECT_EQ(notes, 2) << "one note per camera (line 4 = the swapped row 1)";
  }
}

TEST_F(EurocBadInput, MissingDataCsvThrowsAtOpen) {
  fs::remove(tmp_ / "mav0/cam1/data.csv");
  try {
    EurocSource source(tmp_.path());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(e.source().find("cam1/data.csv"), std::string::npos) << e.what();
  }
}

struct YamlCase {
  const char* name;
  const char* pattern;
  const char* replacement;
  const char* field;
};

class EurocBadSensorYaml : public EurocBadInput, public ::testing::WithParamInterface<YamlCase> {};

TEST_P(EurocBadSensorYaml, ThrowsInputErrorNamingFileAndField) {
  const YamlCase& c = GetParam();
  replace_in(yaml("cam1"), c.pattern, c.replacement);
  try {
    EurocSource source(tmp_.path());
    FAIL() << "expected InputError for " << c.name;
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), yaml("cam1")) << e.what();
    EXPECT_EQ(e.field(), c.field) << e.what();
    if (std::string(c.name) != "missing_distortion") {
      EXPECT_GT(e.line(), 0) << e.what();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, EurocBadSensorYaml,
    ::testing::Values(YamlCase{"T_BS_15_numbers", R"(,\s*0\.0, 0\.0, 0\.0, 1\.0\])", ", 0.0, 0.0, 1.0]", "T_BS.data"},
                      YamlCase{"T_BS_rows_3", R"(rows: 4)", "rows: 3", "T_BS.rows"},
                      YamlCase{"nan_intrinsic", R"(457\.587)", ".nan", "intrinsics"},
                      YamlCase{"text_intrinsic", R"(457\.587)", "abc", "intrinsics"},
                      YamlCase{"three_intrinsics", R"(457\.587, )", "", "intrinsics"},
                      YamlCase{"missing_distortion", R"(distortion_coefficients:)", "distortion_coefs:",
                               "distortion_coefficients"},
                      YamlCase{"equidistant", R"(radial-tangential)", "equidistant", "distortion_model"},
                      YamlCase{"bad_resolution", R"(\[752, 480\])", "[752]", "resolution"},
                      YamlCase{"not_a_rotation", R"(0\.0125552670891)", "0.5", "T_BS.data"}),
    [](const ::testing::TestParamInfo<YamlCase>& info) { return std::string(info.param.name); });

// Identical cam0/cam1 extrinsics (zero baseline) used to abort inside cv::stereoRectify
// (found by tests/fuzz, regressions/euroc/identical_cam_extrinsics.yaml).
TEST_F(EurocBadInput, ZeroBaselineIsAnInputErrorNotAnAbort) {
  std::filesystem::copy_file(yaml("cam0"), yaml("cam1"), std::filesystem::copy_options::overwrite_existing);
  try {
    EurocSource source(tmp_.path());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), yaml("cam1")) << e.what();
    EXPECT_EQ(e.field(), "T_BS") << e.what();
  }
}

TEST_F(EurocBadInput, YamlSyntaxErrorNamesTheFile) {
  replace_in(yaml("cam0"), R"(intrinsics: \[)", "intrinsics: [[");
  try {
    EurocSource source(tmp_.path());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), yaml("cam0"));
    EXPECT_NE(std::string(e.what()).find("YAML"), std::string::npos);
  }
}

}  // namespace
}  // namespace kestrel::datasets
