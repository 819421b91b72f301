// kestrel calibrate stereo: chessboard stereo calibration -> calib.yaml
#include <nlohmann/json.hpp>

#include <cstdio>
#include <iostream>

#include "kestrel/common/cli.h"
#include "kestrel/common/error.h"
#include "kestrel/stereo_depth/calibration.h"

namespace {

namespace ks = kestrel::stereo;

int run_calibrate(const std::vector<std::string>& argv) {
  kestrel::cli::Args args(argv, {"json"});
  const std::string lpat = args.require("left"), rpat = args.require("right"), out = args.require("out");
  const std::string board = args.get("board", "9x6");
  ks::ChessboardCalibrationOptions o;
  o.square_m = args.get_double("square", 0.025);
  o.rectify_alpha = args.get_double("alpha", 0.0);
  const bool json = args.flag("json");
  args.reject_unknown();
  if (std::sscanf(board.c_str(), "%dx%d", &o.board_cols, &o.board_rows) != 2 || o.board_cols < 2 || o.board_rows < 2)
    throw kestrel::cli::UsageError("--board must be COLSxROWS inner corners, e.g. 9x6");
  if (!(o.square_m > 0)) throw kestrel::cli::UsageError("--square must be > 0 (metres)");
  const auto left = ks::glob_sorted(lpat), right = ks::glob_sorted(rpat);
  if (left.empty()) throw kestrel::InputError(lpat, "--left", "no file matches");
  if (right.empty()) throw kestrel::InputError(rpat, "--right", "no file matches");
  const auto res = ks::calibrate_stereo(left, right, o);
  res.calibration.save(out);
  const auto& c = res.calibration;
  if (json) {
    std::cout << nlohmann::json{{"out", out},
                                {"pairs_used", res.used_pairs.size()},
                                {"rejected", res.rejected_pairs},
                                {"rms_px", res.rms_px},
                                {"epipolar_error_px", res.epipolar_error_px},
                                {"fx", c.fx},
                                {"fy", c.fy},
                                {"cx", c.cx},
                                {"cy", c.cy},
                                {"baseline_m", c.baseline_m}}
                     .dump()
              << "\n";
  } else {
    for (const auto& r : res.rejected_pairs) std::printf("rejected %s\n", r.c_str());
    std::printf("used %zu pairs; RMS reprojection error %.4f px; mean epipolar error %.4f px\n", res.used_pairs.size(),
                res.rms_px, res.epipolar_error_px);
    std::printf("rectified fx %.3f fy %.3f cx %.3f cy %.3f baseline %.5f m -> %s\n", c.fx, c.fy, c.cx, c.cy,
                c.baseline_m, out.c_str());
  }
  return kestrel::cli::kOk;
}

}  // namespace

KESTREL_REGISTER_COMMAND("calibrate stereo", "stereo calibration from chessboard pairs -> calib.yaml",
                         "kestrel calibrate stereo --left 'L*.png' --right 'R*.png' [--board 9x6] [--square 0.025]\n"
                         "                         [--alpha 0] --out calib.yaml [--json]\n"
                         "  Glob patterns (quote them), sorted and paired in order. Pairs where the board is not\n"
                         "  found are rejected and listed. Reports the RMS reprojection error and the mean\n"
                         "  epipolar error (|y_l - y_r| of rectified corners).\n",
                         run_calibrate);
