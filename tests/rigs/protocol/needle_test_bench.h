// The needle protocols' tests: the shipped needle-sim bench (with edits),
// and the calibration documents the tracker loads, written as the session's
// cal-camera and cal-mirror stages would (here from the twin's truth, or
// the truth perturbed by a draw from the stated intrinsics covariance: a
// Monte Carlo over calibrations).
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <string>
#include <vector>
#include <cmath>

#include <gtest/gtest.h>

#include "libcal/camera/lens_model.h"
#include "libcal/chain/error_budget.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/chain_run.h"
#include "rigs/protocol/protocol.h"
#include "tests/rigs/protocol/test_bench.h"

namespace calbench::rigs::testing {

inline nlohmann::json NeedleSimBench() { return ShippedBenchJson("needle-sim"); }

inline RigidTransform TrueMount(const nlohmann::json& bench) {
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = bench["needle_camera"]["T_transducer_camera"][r][c].get<double>();
  return RigidTransform(m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>());
}

inline Provenance NeedleTestProvenance() {
  ProvenanceRequest req;
  req.tool = "needle-protocol-test";
  return MakeProvenance(req);
}

inline CameraRecord CameraRecordOf(const LensModel& lens, const std::optional<Eigen::MatrixXd>& covariance) {
  return {"camera", "camera", lens.name(), lens.intrinsics(), {lens.imager().width, lens.imager().height},
          covariance, 0.1};
}

// The intrinsics document (with covariance if given) and the
// camera-to-transducer document made with the same camera.
inline ChainCalibrations WriteNeedleCalibrations(const std::filesystem::path& dir, const LensModel& lens,
                                                 const RigidTransform& T_transducer_camera,
                                                 const std::optional<Eigen::MatrixXd>& covariance = std::nullopt) {
  std::filesystem::create_directories(dir);
  ChainCalibrations c;
  c.camera_intrinsics = dir / "camera.json";
  c.camera_to_transducer = dir / "camera-to-transducer.json";
  CalibrationDocument cam;
  cam.kind = DocumentKind::kCameraIntrinsics;
  cam.frames = {{"camera", "needle camera"}};
  cam.cameras.push_back(CameraRecordOf(lens, covariance));
  cam.provenance = NeedleTestProvenance();
  WriteDocument(c.camera_intrinsics, cam, {.force = true});
  CalibrationDocument c2t;
  c2t.kind = DocumentKind::kCameraToTransducer;
  c2t.frames = {{"camera", "needle camera"}, {"transducer", "transducer"}};
  c2t.transforms.push_back({"T_transducer_camera", "transducer", "camera", T_transducer_camera, std::nullopt});
  c2t.cameras.push_back(CameraRecordOf(lens, covariance));
  c2t.provenance = NeedleTestProvenance();
  WriteDocument(c.camera_to_transducer, c2t, {.force = true});
  return c;
}

// A calibration of the needle paper's camera with the given 1-sigma
// errors of (fx, fy, cx, cy) (distortion exact), drawn from seed: the
// document states the covariance it was drawn from.
inline LensModel DrawIntrinsics(const LensModel& truth, const Eigen::Vector4d& sigma, unsigned seed,
                                Eigen::MatrixXd* covariance) {
  const int n = int(truth.intrinsics().size());
  *covariance = Eigen::MatrixXd::Zero(n, n);
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> v = truth.intrinsics();
  for (int i = 0; i < 4; ++i) {
    (*covariance)(i, i) = sigma[i] * sigma[i];
    v[size_t(i)] += sigma[i] * g(rng);
  }
  return LensModel(truth.name(), v, truth.imager());
}

}  // namespace calbench::rigs::testing

namespace calbench::rigs::testing {

// The shipped bench, rendered with one sample per pixel (a quarter of the
// rays of the shipped 2 x 2; the 0.6 px optical blur keeps the edges
// smooth), its rays unprojected on a 4 px lattice (1/16 of the one-off
// mrcal unprojections, ~1.5 s per process otherwise; the lens is smooth)
// and without the clutter plane (a plain background; the
// extraction's robustness to clutter is libcal/needle's tests' subject, and
// at one sample per pixel the cluttered frames lose edges): the tests'
// cheap frames. Their edge points are noisier than the shipped render's
// 0.15 px: the budget states 0.3 px for them.
inline nlohmann::json CheapBench() {
  nlohmann::json bench = NeedleSimBench();
  bench["needle_camera"]["render"]["samples_per_axis"] = 1;
  bench["needle_camera"]["tracker"]["edge_sigma_px"] = 0.3;
  bench["needle_camera"]["render"]["ray_lattice_step_px"] = 4;
  bench["needle_camera"].erase("clutter");
  return bench;
}

}  // namespace calbench::rigs::testing

namespace calbench::rigs::testing {

// A request for a run named `name` in dir (its bench file written there).
inline ChainRunRequest NeedleRunRequest(const TempDir& dir, const std::string& name, const nlohmann::json& bench,
                                        const ChainCalibrations& calibrations, const nlohmann::json& parameters,
                                        std::vector<std::string>* progress = nullptr) {
  ChainRunRequest r;
  r.bench_file = dir / (name + "-bench.json");
  std::ofstream(r.bench_file) << bench.dump(2);
  r.fixtures_root = CALBENCH_FIXTURES_DIR;
  r.run_dir = dir / name;
  r.calibrations = calibrations;
  r.parameters = parameters;
  if (progress) r.progress = [progress](const std::string& line) { progress->push_back(line); };
  return r;
}

// What a needle protocol (RunGridProtocol, RunPivotProtocol) refuses
// `bench` with before anything moves: "bench: " and a BenchError's
// message, or "protocol: " and a ProtocolError's; "" when it runs. The
// tracker's documents are exact (the bench's own camera and mount).
template <typename Run>
std::string NeedleRefusalOf(Run run, const nlohmann::json& bench,
                            const nlohmann::json& parameters = nlohmann::json::object()) {
  TempDir dir;
  const ChainCalibrations cal = WriteNeedleCalibrations(dir / "cal", NeedlePaperCamera(), TrueMount(bench));
  try {
    run(NeedleRunRequest(dir, "run", bench, cal, parameters));
  } catch (const BenchError& e) {
    return std::string("bench: ") + e.what();
  } catch (const ProtocolError& e) {
    return std::string("protocol: ") + e.what();
  }
  return "";
}

inline double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}
// Sample standard deviation (n - 1).
inline double Std(const std::vector<double>& v) {
  const double m = Mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / double(v.size() - 1));
}

// One run of a needle protocol's Monte Carlo over calibrations: the cheap
// bench with its render (sensor noise) seeded by render_seed, and the
// tracker's intrinsics document drawn with intrinsics_seed from the
// covariance it states (fx, fy 2 px, cx, cy 1.5 px; distortion and the
// camera-to-transducer document exact), written to dir/cal<run>.
struct NeedleMonteCarloRun {
  nlohmann::json bench;
  ChainCalibrations calibrations;
};
inline NeedleMonteCarloRun NeedleMonteCarloSetUp(const TempDir& dir, int run, unsigned intrinsics_seed,
                                                 int render_seed) {
  NeedleMonteCarloRun r;
  r.bench = CheapBench();
  Eigen::MatrixXd covariance;
  const LensModel drawn = DrawIntrinsics(NeedlePaperCamera(), {2, 2, 1.5, 1.5}, intrinsics_seed, &covariance);
  r.calibrations = WriteNeedleCalibrations(dir / ("cal" + std::to_string(run)), drawn, TrueMount(r.bench), covariance);
  r.bench["needle_camera"]["render"]["seed"] = render_seed;
  return r;
}

// The Monte Carlo's figures, one per run: the twin's truth, the live run's
// evaluated figure, the budget's prediction.
struct NeedleMonteCarloFigures {
  std::vector<double> truth, evaluated, predicted;

  // Also checks that the budget measured the evaluated figure.
  void Add(double true_figure, double evaluated_figure, const chain::ErrorBudget& budget) {
    EXPECT_EQ(budget.measured_rms_mm, evaluated_figure);
    truth.push_back(true_figure);
    evaluated.push_back(evaluated_figure);
    predicted.push_back(budget.predicted_rms_mm);
  }

  // The evaluated RMS pooled over the runs.
  double PooledRms() const {
    std::vector<double> squares;
    for (double e : evaluated) squares.push_back(e * e);
    return std::sqrt(Mean(squares));
  }
};

// The budget's predicted RMS, averaged over the runs, within 20 % of the
// measured RMS pooled over them.
inline void ExpectTheBudgetPredictsThePooledRms(const NeedleMonteCarloFigures& f) {
  const double measured = f.PooledRms();
  EXPECT_NEAR(Mean(f.predicted), measured, 0.2 * measured) << "predicted " << Mean(f.predicted) << " mm";
}

}  // namespace calbench::rigs::testing
