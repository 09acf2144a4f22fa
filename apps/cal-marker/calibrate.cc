#include "apps/cal-marker/calibrate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <numbers>

#include "apps/cal-intrinsics/outputs.h"
#include "apps/cal-marker/analyze.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/provenance.h"
#include "libcal/marker/design_analysis.h"
#include "libcal/marker/shape_calibration_document.h"
#include "libcal/marker/volume_recording.h"
#include "libcal/report/figures.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/marker_protocol.h"

namespace calbench::markerapp {
namespace {

namespace fs = std::filesystem;
constexpr double kTwoPi = 2 * std::numbers::pi;
constexpr double kDeg = std::numbers::pi / 180;
constexpr int kCurveSamples = 361;  // theta samples of the drawn curves

std::string Where(const MarkerLocation& w) {
  return "(" + Num(w.x, 1) + ", " + Num(w.z, 1) + " mm, " + Num(w.phi / kDeg, 1) + " deg)";
}

struct SquaredSums {
  double theta_nominal = 0, theta_corrected = 0, t_nominal = 0, t_corrected = 0;
};

double Rms(const std::vector<double>& e) {
  double sum = 0;
  for (double v : e) sum += v * v;
  return e.empty() ? 0 : std::sqrt(sum / double(e.size()));
}

std::string ShaftOffsetText(bool shared) {
  return shared ? "one shaft offset shared by the locations: their shift along the shaft corrected"
                : "each location's shaft offset its own unknown";
}

bool InsideSpan(const std::vector<LocationCorrection>& corrections, const MarkerLocation& w) {
  constexpr double kSlack = 1e-9;
  double lo[3] = {1e300, 1e300, 1e300}, hi[3] = {-1e300, -1e300, -1e300};
  for (const LocationCorrection& c : corrections) {
    const double v[3] = {c.where.x, c.where.z, c.where.phi};
    for (int k = 0; k < 3; ++k) lo[k] = std::min(lo[k], v[k]), hi[k] = std::max(hi[k], v[k]);
  }
  const double v[3] = {w.x, w.z, w.phi};
  for (int k = 0; k < 3; ++k)
    if (v[k] < lo[k] - kSlack || v[k] > hi[k] + kSlack) return false;
  return true;
}

// Shapes at the calibration locations and the nominal, sampled for the plots.
std::vector<double> Thetas() {
  std::vector<double> t;
  for (int k = 0; k < kCurveSamples; ++k) t.push_back(kTwoPi * k / (kCurveSamples - 1) * (1 - 1e-9));
  return t;
}

std::vector<double> RidgeCurveOf(const MarkerShape& shape, int ridge, const std::vector<double>& theta) {
  std::vector<double> y;
  for (double t : theta) y.push_back(shape.Value(t)(ridge));
  return y;
}

const report::Rgb kRidgeColours[6] = {{30, 90, 200}, {200, 40, 40}, {40, 150, 60},
                                      {150, 60, 170}, {230, 140, 20}, {20, 160, 170}};

report::Rgb RidgeColour(int i) { return kRidgeColours[i % 6]; }

void AddShapeFigures(report::HtmlReport& page, const ShapeCalibration& cal) {
  const MarkerShape& nominal = cal.nominal();
  const std::vector<double> theta = Thetas();
  const int n = nominal.ridges();
  // A jump of the design is far larger than the correction (0.3 mm).
  constexpr double kJump = 1.0;
  report::PlotSpec shapes;
  shapes.title = "Marker shape f*(theta) at the " + std::to_string(cal.corrections().size()) +
                 " calibration locations against the nominal " + nominal.name();
  shapes.x = {"theta (rad)", 0.0, kTwoPi};
  shapes.y = {"ridge position along the shaft l - t (mm)", std::nullopt, std::nullopt};
  report::PlotSpec corrections;
  corrections.title = "Shape correction f* - f (method 1) at the calibration locations";
  corrections.x = {"theta (rad)", 0.0, kTwoPi};
  corrections.y = {"correction (mm)", std::nullopt, std::nullopt};
  for (int i = 0; i < n; ++i) {
    const std::vector<double> f = RidgeCurveOf(nominal, i, theta);
    bool named = false;
    for (const LocationCorrection& c : cal.corrections()) {
      const MarkerShape measured = AddShapeCorrection(nominal, c.ridges, "measured");
      const std::vector<double> fm = RidgeCurveOf(measured, i, theta);
      std::vector<double> delta(fm.size());
      for (std::size_t k = 0; k < fm.size(); ++k) delta[k] = fm[k] - f[k];
      const std::string name = named ? "" : "ridge " + std::to_string(i + 1) + ", measured";
      for (report::Series& s : SplitSeries(name, theta, fm, kJump, RidgeColour(i), 1e300, 1))
        shapes.series.push_back(std::move(s));
      for (report::Series& s : SplitSeries(named ? "" : "ridge " + std::to_string(i + 1), theta, delta, kJump,
                                           RidgeColour(i), 1e300, 1))
        corrections.series.push_back(std::move(s));
      named = true;
    }
    for (report::Series& s : SplitSeries(i == 0 ? "nominal" : "", theta, f, kJump, {0, 0, 0}, 1e300, 2.5))
      shapes.series.push_back(std::move(s));
  }
  page.AddFigure("shape_at_locations.png", "f*(theta) at every calibration location (thin, per ridge) and the "
                 "nominal shape (black), as Fig. 18 of the paper",
                 [shapes](const fs::path& png) { report::WritePlotPng(png, shapes); });
  page.AddFigure("shape_correction.png", "the fitted correction f* - f per ridge, one line per calibration location",
                 [corrections](const fs::path& png) { report::WritePlotPng(png, corrections); });
}

void AddHeldOut(report::HtmlReport& page, const ShapeCalibration& cal, const RidgeRecording& recording,
                const std::vector<HeldOutLocation>& held_out, CorrectionMethod method, bool shared_shaft_offset) {
  page.AddSection("Held-out locations: errors before and after the correction");
  const NoiseFloor floor = PredictedNoiseFloor(cal.nominal(), recording.ridge_noise_mm);
  const HeldOutSummary in = Summarise(held_out, true), out = Summarise(held_out, false);
  std::string text = std::string("The solve's theta error against the encoder and its t error (after removing ") +
                     (shared_shaft_offset ? "the one mean over all held-out frames, the shaft offset the locations "
                                            "share"
                                          : "the mean over the location, the location's unknown shaft offset") +
                     "), with the nominal shape and corrected by "
                     "method " + std::to_string(int(method)) + " (eq. 38 between the calibration locations). ";
  if (in.locations > 0)
    text += "Inside the region the calibration locations span (" + std::to_string(in.locations) +
            " locations): RMS theta " + Num(in.theta_rms_nominal, 4) + " -> " + Num(in.theta_rms_corrected, 4) +
            " rad, RMS t " + Num(in.t_rms_nominal, 4) + " -> " + Num(in.t_rms_corrected, 4) + " mm. ";
  if (recording.ridge_noise_mm > 0)
    text += "The noise floor of eqs. (20)-(21) for the stated ridge noise " + Num(recording.ridge_noise_mm, 3) +
            " mm is " + Num(floor.theta, 4) + " rad and " + Num(floor.t, 4) + " mm. ";
  if (out.locations > 0 && in.locations > 0)
    text += "Outside that region (" + std::to_string(out.locations) + " locations) the corrected errors are RMS theta " +
            Num(out.theta_rms_corrected, 4) + " rad and t " + Num(out.t_rms_corrected, 4) + " mm, " +
            Num(out.theta_rms_corrected / std::max(in.theta_rms_corrected, 1e-12), 2) + "x and " +
            Num(out.t_rms_corrected / std::max(in.t_rms_corrected, 1e-12), 2) + "x those inside. ";
  text += "Between the calibration locations the correction is eq. (38), a weighted mean, applied to what an "
          "affine trend over (x, z, w phi) fitted to them leaves: the trend extrapolates, the remainder does "
          "not, so the interpolation error grows with the distance outside the region they span (calibrate "
          "where the instrument will be tracked).";
  page.AddParagraph(text);
  report::Table table{"Per held-out location (RMS over its frames)",
                      {"x (mm)", "z (mm)", "phi (deg)", "inside", "d to nearest (mm)", "frames", "theta nominal (rad)",
                       "theta corrected (rad)", "t nominal (mm)", "t corrected (mm)"},
                      {}};
  report::Series nominal_theta{"nominal shape", {}, {}, {}, report::Mark::kPoints, report::Rgb{200, 40, 40}, 8};
  report::Series corrected_theta{"corrected (method " + std::to_string(int(method)) + ")", {}, {}, {},
                                 report::Mark::kPoints, report::Rgb{30, 90, 200}, 8};
  for (const HeldOutLocation& h : held_out) {
    table.rows.push_back({Num(h.where.x, 1), Num(h.where.z, 1), Num(h.where.phi / kDeg, 1), h.inside ? "yes" : "no",
                          Num(h.distance, 1), std::to_string(h.frames), Num(h.theta_rms_nominal, 4),
                          Num(h.theta_rms_corrected, 4), Num(h.t_rms_nominal, 4), Num(h.t_rms_corrected, 4)});
    nominal_theta.x.push_back(h.distance), nominal_theta.y.push_back(h.theta_rms_nominal);
    corrected_theta.x.push_back(h.distance), corrected_theta.y.push_back(h.theta_rms_corrected);
  }
  page.AddTable(table);
  report::PlotSpec plot;
  plot.title = "Held-out RMS theta error against the distance to the nearest calibration location";
  plot.x = {"d_m of eq. (38) to the nearest calibration location (mm, " + Num(cal.mm_per_radian(), 0) + " mm/rad)",
            0.0, std::nullopt};
  plot.y = {"RMS theta error (rad)", 0.0, std::nullopt};
  plot.series = {nominal_theta, corrected_theta};
  if (recording.ridge_noise_mm > 0) plot.bands.push_back({"noise floor eps_theta delta l", 0, floor.theta, std::nullopt});
  page.AddFigure("held_out_errors.png", "RMS theta error per held-out location, nominal and corrected",
                 [plot](const fs::path& png) { report::WritePlotPng(png, plot); });
}

MarkerShape NominalShape(const std::string& shape_argument, const std::string& source, const RidgeRecording& r,
                         const fs::path& fixtures) {
  if (shape_argument.empty() && r.shape_id.empty())
    throw RidgeRecordingError("recording " + source + " does not name its marker shape; give it with --shape");
  MarkerShape shape = LoadShapeArgument(shape_argument.empty() ? r.shape_id : shape_argument, fixtures);
  if (shape.ridges() != r.ridges)
    throw RidgeRecordingError("recording " + source + " has " + std::to_string(r.ridges) + " ridges, the shape " +
                              shape.name() + " has " + std::to_string(shape.ridges()));
  return shape;
}

nlohmann::json HeldOutJson(const std::vector<HeldOutLocation>& held_out, CorrectionMethod method) {
  nlohmann::json out = nlohmann::json::object();
  out["method"] = int(method);
  for (const bool inside : {true, false}) {
    const HeldOutSummary s = Summarise(held_out, inside);
    if (s.locations == 0) continue;
    out[inside ? "inside_span" : "outside_span"] = {
        {"locations", s.locations},           {"frames", s.frames},
        {"theta_rms_nominal_rad", s.theta_rms_nominal}, {"theta_rms_corrected_rad", s.theta_rms_corrected},
        {"t_rms_nominal_mm", s.t_rms_nominal},          {"t_rms_corrected_mm", s.t_rms_corrected}};
  }
  return out;
}

}  // namespace

CLI::App* AddCalibrateCommand(CLI::App& app, CalibrateArgs& a) {
  CLI::App* sub = app.add_subcommand("calibrate", "marker shape calibration from a ridge recording (Section IV-B)");
  auto* recording =
      sub->add_option("--recording", a.recording, "ridge recording (JSON or CSV, libcal/marker/ridge_recording.h)");
  auto* bench = sub->add_option("--bench", a.bench, "record on this marker bench (file or id) first, then calibrate")
                    ->excludes(recording);
  sub->add_option("--volumes", a.volumes,
                  "a folder of locations recorded as volumes (<set>-NN/manifest.json + one MetaImage per frame, "
                  "README): the marker tracker turns each into ridge frames")
      ->excludes(recording)
      ->excludes(bench);
  sub->add_option("--run-dir", a.run_dir, "with --bench: the run folder to record into")->needs(bench);
  sub->add_flag("--keep-volumes", a.keep_volumes,
                "with --bench (volume-twin ridges): keep the volumes imaged in <run-dir>/volumes, for --volumes")
      ->needs(bench);
  sub->add_flag("--resume", a.resume, "with --bench: continue the run in --run-dir")->needs(bench);
  sub->add_option("--turns", a.turns, "with --bench: turns per calibration location (default: the bench's)")
      ->needs(bench)
      ->check(CLI::Range(2.0, 100.0));
  sub->add_option("--frames-per-turn", a.frames_per_turn, "with --bench: frames per turn (default: the bench's)")
      ->needs(bench)
      ->check(CLI::Range(8, 100000));
  sub->add_option("--validation-locations", a.validation_locations,
                  "with --bench: held-out locations (default: the bench's)")
      ->needs(bench)
      ->check(CLI::Range(0, 1000));
  sub->add_option("--shape", a.shape, "the nominal shape: fixture id or file (default: the recording's shape_id)");
  sub->add_option("-o,--output", a.output, "the marker-shape calibration document to write")->required();
  sub->add_option("--method", a.method, "the correction the held-out errors are given for: 1 shape, 2 error curves")
      ->capture_default_str()
      ->check(CLI::IsMember({1, 2}));
  sub->add_option("--mm-per-radian", a.fit.mm_per_radian, "w of eq. (38): mm of image distance per radian of pitch")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  sub->add_option("--interpolation", a.fit.interpolation,
                  "between the locations: affine-trend+eq38 (default: an affine trend over (x, z, w phi) plus eq. (38) "
                  "of its remainder) or eq38 (eq. (38) alone, as the paper writes it)")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, ShapeInterpolation>{
              {"affine-trend+eq38", ShapeInterpolation::kAffineTrendPlusInverseDistance},
              {"eq38", ShapeInterpolation::kInverseDistance}},
          CLI::ignore_case));
  sub->add_option("--min-frames", a.fit.min_ridge_samples,
                  "frames a calibration location needs each ridge detected in (a short recording may lower it; "
                  "cross-validation still needs 3 samples per coefficient in every fold)")
      ->capture_default_str()
      ->check(CLI::Range(8, 100000));
  sub->add_flag("--shared-shaft-offset", a.fit.shared_shaft_offset,
                "the locations' t are known relative to one place (a robot places the marker with the image "
                "registration known): the shift along the shaft that changes between the locations (the imaging's, "
                "with depth) is corrected too, and the held-out t errors are taken about one offset for all; "
                "default: each location's offset along the shaft is its own unknown (the paper)");
  sub->add_option("--max-order", a.fit.max_order, "highest Fourier order cross-validation may choose")
      ->capture_default_str()
      ->check(CLI::Range(1, 32));
  return sub;
}

void CheckCalibrateArgs(const CalibrateArgs& a) {
  if (a.recording.empty() && a.bench.empty() && a.volumes.empty())
    throw CLI::RequiredError("--recording, --volumes or --bench");
  if (!a.bench.empty() && a.run_dir.empty()) throw CLI::RequiredError("--run-dir (with --bench)");
  if (a.resume && (a.turns > 0 || a.frames_per_turn > 0 || a.validation_locations >= 0 || a.keep_volumes))
    throw CLI::ValidationError("--resume", "the run in --run-dir fixes the protocol; drop --turns, --frames-per-turn, "
                                           "--validation-locations and --keep-volumes");
  if (a.fit.max_order < a.fit.min_order)
    throw CLI::ValidationError("--max-order", "must be at least " + std::to_string(a.fit.min_order));
}

std::vector<HeldOutLocation> EvaluateHeldOut(const ShapeCalibration& cal, const std::vector<LocationRecording>& validation,
                                             CorrectionMethod method, bool shared_shaft_offset) {
  const PoseSolver nominal(cal.nominal());
  std::vector<HeldOutLocation> out;
  std::vector<std::vector<double>> t_nominal(validation.size()), t_corrected(validation.size());
  for (std::size_t m = 0; m < validation.size(); ++m) {
    const LocationRecording& r = validation[m];
    const MarkerSolver corrected(cal, r.where, method);
    HeldOutLocation h;
    h.where = r.where;
    h.inside = InsideSpan(cal.corrections(), r.where);
    h.distance = std::numeric_limits<double>::infinity();
    for (const LocationCorrection& c : cal.corrections()) h.distance = std::min(h.distance, cal.Distance(r.where, c.where));
    std::vector<double> theta_nominal, theta_corrected;
    for (const RidgeSample& s : r.samples) {
      if (s.l.size() != cal.nominal().ridges() || !s.l.allFinite()) continue;  // a tracker cannot solve it either
      const PoseSolution a = nominal.Solve(s.l), b = corrected.Solve(s.l);
      theta_nominal.push_back(AngleDifference(a.theta, s.theta));
      theta_corrected.push_back(AngleDifference(b.theta, s.theta));
      t_nominal[m].push_back(a.t - s.t);
      t_corrected[m].push_back(b.t - s.t);
    }
    h.frames = int(theta_nominal.size());
    h.theta_rms_nominal = Rms(theta_nominal);
    h.theta_rms_corrected = Rms(theta_corrected);
    out.push_back(h);
  }
  // The t offset removed: each location's own, or the one all share.
  const auto centred = [&](const std::vector<std::vector<double>>& t) {
    std::vector<double> means(t.size(), 0.0);
    double sum = 0, count = 0;
    for (std::size_t m = 0; m < t.size(); ++m) {
      for (double v : t[m]) means[m] += v / double(t[m].size()), sum += v, count += 1;
    }
    std::vector<double> rms(t.size(), 0.0);
    for (std::size_t m = 0; m < t.size(); ++m) {
      std::vector<double> e = t[m];
      const double mean = shared_shaft_offset ? sum / std::max(count, 1.0) : means[m];
      for (double& v : e) v -= mean;
      rms[m] = Rms(e);
    }
    return rms;
  };
  const std::vector<double> rms_nominal = centred(t_nominal), rms_corrected = centred(t_corrected);
  for (std::size_t m = 0; m < out.size(); ++m) {
    out[m].t_rms_nominal = rms_nominal[m];
    out[m].t_rms_corrected = rms_corrected[m];
  }
  return out;
}

HeldOutSummary Summarise(const std::vector<HeldOutLocation>& held_out, bool inside) {
  HeldOutSummary s;
  SquaredSums sum;
  for (const HeldOutLocation& h : held_out) {
    if (h.inside != inside || h.frames == 0) continue;
    ++s.locations;
    s.frames += h.frames;
    sum.theta_nominal += h.frames * h.theta_rms_nominal * h.theta_rms_nominal;
    sum.theta_corrected += h.frames * h.theta_rms_corrected * h.theta_rms_corrected;
    sum.t_nominal += h.frames * h.t_rms_nominal * h.t_rms_nominal;
    sum.t_corrected += h.frames * h.t_rms_corrected * h.t_rms_corrected;
  }
  if (s.frames == 0) return s;
  s.theta_rms_nominal = std::sqrt(sum.theta_nominal / s.frames);
  s.theta_rms_corrected = std::sqrt(sum.theta_corrected / s.frames);
  s.t_rms_nominal = std::sqrt(sum.t_nominal / s.frames);
  s.t_rms_corrected = std::sqrt(sum.t_corrected / s.frames);
  return s;
}

NoiseFloor PredictedNoiseFloor(const MarkerShape& shape, double delta_l) {
  const ErrorFactorCurve c = SampleErrorFactors(shape, 1024);
  double theta = 0, t = 0;
  for (std::size_t k = 0; k < c.theta.size(); ++k) theta += c.eps_theta[k] * c.eps_theta[k], t += c.eps_t[k] * c.eps_t[k];
  return {delta_l * std::sqrt(theta / double(c.theta.size())), delta_l * std::sqrt(t / double(c.theta.size()))};
}

report::HtmlReport CalibrationReport(const ShapeCalibration& cal, const RidgeRecording& recording,
                                     const std::vector<HeldOutLocation>& held_out, CorrectionMethod method,
                                     bool shared_shaft_offset) {
  report::HtmlReport page("Marker shape calibration: " + cal.nominal().name());
  page.AddSection("Summary");
  int frames = 0;
  for (const LocationRecording& r : recording.calibration) frames += int(r.samples.size());
  page.AddParagraph(std::to_string(recording.calibration.size()) + " calibration locations (" +
                    std::to_string(frames) + " frames), " + std::to_string(recording.validation.size()) +
                    " held-out locations; method 1 (per-ridge Fourier correction of the shape) and method 2 (error "
                    "curves of theta and t) fitted at each (Section IV-B), interpolated by " +
                    (cal.interpolation() == ShapeInterpolation::kInverseDistance
                         ? std::string("eq. (38)")
                         : std::string("an affine trend over (x, z, w phi) plus eq. (38) of its remainder")) +
                    " with w = " + Num(cal.mm_per_radian(), 1) + " mm/rad; " + ShaftOffsetText(shared_shaft_offset) +
                    ". Equations refer to Stoll, Ren, Dupont, IEEE TMI 2012.");
  page.AddSection("Measured shape at the calibration locations (Fig. 18)");
  AddShapeFigures(page, cal);
  report::Table orders{"Fourier order chosen by cross-validation per location, and its CV RMS",
                       {"#", "x (mm)", "z (mm)", "phi (deg)", "order (shape)", "CV RMS (mm)", "order (theta)",
                        "CV RMS (rad)", "order (t)", "CV RMS (mm)"},
                       {}};
  for (std::size_t m = 0; m < cal.corrections().size(); ++m) {
    const LocationCorrection& c = cal.corrections()[m];
    orders.rows.push_back({std::to_string(m), Num(c.where.x, 1), Num(c.where.z, 1), Num(c.where.phi / kDeg, 1),
                           std::to_string(c.order), Num(c.cv_rms, 4), std::to_string(c.theta_order),
                           Num(c.theta_cv_rms, 4), std::to_string(c.t_order), Num(c.t_cv_rms, 4)});
  }
  page.AddTable(orders);
  if (!held_out.empty()) AddHeldOut(page, cal, recording, held_out, method, shared_shaft_offset);
  return page;
}

namespace {

// " (skipped: calibration-03: ...; ...)" or "".
std::string SkippedNote(const nlohmann::json& skipped) {
  std::string s;
  for (const nlohmann::json& k : skipped)
    s += (s.empty() ? " (skipped: " : "; ") + k.at("location").get<std::string>() + ": " + k.at("reason").get<std::string>();
  return s.empty() ? s : s + ")";
}

// One recorded location tracked into its ridge frames; nullopt (with the
// reason in `problem`) when it cannot enter the calibration.
std::optional<LocationRecording> TrackLocation(const fs::path& dir, const VolumeLocationManifest& m,
                                               const PoseSolver& solver, int min_ridge_samples, std::string& problem) {
  const TurnTrack track =
      TrackRecordedLocation(solver, m, [&](std::size_t k) { return ReadRecordedVolume(m, dir, k); });
  problem = TrackedLocationProblem(track, m, min_ridge_samples);
  std::string line = "  " + dir.filename().string() + " " + Where(m.where) + ": ";
  if (!problem.empty()) {
    Say(line + "SKIPPED, " + problem);
    return std::nullopt;
  }
  line += std::to_string(m.frames.size()) + " frames, " + std::to_string(TrackedFrames(track)) + " tracked";
  // Frames whose file cannot be used are named (the first of them).
  const int bad = track.Count(TurnFrameStatus::kUnreadable) + track.Count(TurnFrameStatus::kWrongGeometry);
  for (const TurnFrame& f : track.frames) {
    if (bad == 0 || (f.status != TurnFrameStatus::kUnreadable && f.status != TurnFrameStatus::kWrongGeometry)) continue;
    line += ", " + std::to_string(bad) + " unusable volume file" + (bad > 1 ? "s" : "") + " (first: " + f.detail + ")";
    break;
  }
  Say(line);
  return track.recording;
}

}  // namespace

RidgeRecording RecordingFromVolumes(const fs::path& dir, const std::string& shape_argument, const fs::path& fixtures,
                                    int min_ridge_samples, nlohmann::json& skipped) {
  const std::vector<fs::path> folders = ListVolumeLocations(dir);
  Say("volumes " + dir.string() + ": " + std::to_string(folders.size()) + " recorded locations; tracking each turn");
  struct Entry {
    VolumeLocationManifest manifest;
    fs::path folder;
  };
  std::vector<Entry> entries;
  const auto skip = [&](const fs::path& folder, const std::string& reason) {
    skipped.push_back({{"location", folder.filename().string()}, {"reason", reason}});
    Say("  " + folder.filename().string() + ": SKIPPED, " + reason);
  };
  for (const fs::path& folder : folders) {
    try {
      entries.push_back({ReadVolumeManifest(folder), folder});
    } catch (const std::exception& e) {
      skip(folder, e.what());
    }
  }
  if (entries.empty()) throw RidgeRecordingError(dir.string() + ": no readable location manifest" + SkippedNote(skipped));
  // Calibration locations first, each set in index order (as a bench records them).
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& x, const Entry& y) {
    return std::pair(x.manifest.set != "calibration", x.manifest.index) <
           std::pair(y.manifest.set != "calibration", y.manifest.index);
  });
  const VolumeLocationManifest& first = entries.front().manifest;
  RidgeRecording out;
  out.shape_id = first.shape_id;
  out.ridges = first.ridges;
  out.ridge_noise_mm = first.ridge_noise_mm;
  const MarkerShape nominal = LoadShapeArgument(shape_argument.empty() ? first.shape_id : shape_argument, fixtures);
  if (nominal.ridges() != first.ridges)
    throw RidgeRecordingError(entries.front().folder.string() + ": the manifest states " + std::to_string(first.ridges) +
                              " ridges, the shape " + nominal.name() + " has " + std::to_string(nominal.ridges()));
  RequireUniqueSolution(nominal);
  const PoseSolver solver(nominal);
  int calibration_skipped = 0;
  for (const Entry& e : entries) {
    const VolumeLocationManifest& m = e.manifest;
    std::string problem;
    if (m.shape_id != first.shape_id || m.ridges != first.ridges) {
      problem = "the manifest's shape " + m.shape_id + " (" + std::to_string(m.ridges) + " ridges) is not the first "
                "location's " + first.shape_id + " (" + std::to_string(first.ridges) + ")";
      skip(e.folder, problem);
    } else if (std::optional<LocationRecording> r = TrackLocation(e.folder, m, solver, min_ridge_samples, problem)) {
      (m.set == "calibration" ? out.calibration : out.validation).push_back(std::move(*r));
      continue;
    } else {
      skipped.push_back({{"location", e.folder.filename().string()}, {"reason", problem}});
    }
    calibration_skipped += m.set == "calibration" ? 1 : 0;
  }
  // The fit needs at least 4 locations not in one plane of (x, z, phi).
  constexpr std::size_t kMinLocations = 4;
  if (out.calibration.size() < kMinLocations)
    throw RidgeRecordingError(dir.string() + ": " + std::to_string(out.calibration.size()) +
                              " usable calibration locations remain (" + std::to_string(calibration_skipped) +
                              " skipped), the calibration needs at least " + std::to_string(kMinLocations) +
                              " spanning (x, z, phi)" + SkippedNote(skipped));
  return out;
}

namespace {

// Records on the bench into a.run_dir; returns the run's recording file.
// Throws RidgeRecordingError when the run does not complete (the locations
// recorded are kept for --resume).
fs::path Acquire(const CalibrateArgs& a, const CommonOptions& c, const fs::path& fixtures) {
  const fs::path bench_file = rigs::ResolveBenchFile(a.bench, fixtures);
  rigs::MarkerRig rig = rigs::LoadMarkerRig(bench_file, fixtures);
  rigs::MarkerParams params = a.resume ? rigs::MarkerParamsFromRun(a.run_dir) : rig.acquisition;
  if (a.turns > 0) params.turns = a.turns;
  if (a.frames_per_turn > 0) params.frames_per_turn = a.frames_per_turn;
  if (a.validation_locations >= 0) params.validation_locations = a.validation_locations;
  if (a.keep_volumes) params.keep_volumes = true;
  const rigs::RunInfo info{std::string(CALBENCH_VERSION) + "+" + CALBENCH_GIT_HASH, c.operator_name, bench_file,
                           rig.bench.sha256};
  rigs::RunControl control;
  Say("recording on " + rig.bench.name + " into " + a.run_dir + (a.resume ? " (resumed)" : "") + ": 15 calibration " +
      "locations x " + Num(params.turns, 1) + " turns, " + std::to_string(params.validation_locations) +
      " held-out locations, " + std::to_string(params.frames_per_turn) + " frames a turn");
  const auto progress = [](const std::string& line) { Say("  " + line); };
  const rigs::RunResult r = a.resume ? rigs::ResumeMarkerRun(rig, params, a.run_dir, info, control, progress)
                                     : rigs::StartMarkerRun(rig, params, a.run_dir, info, control, progress);
  if (r.status != rigs::RunStatus::completed)
    throw RidgeRecordingError("recording " + std::string(rigs::ToString(r.status)) + " at step " +
                              std::to_string(r.next_step) + ": " + r.message + "; the locations recorded are kept in " +
                              a.run_dir + " (fix the device, then continue with --resume)");
  return rigs::MarkerRunRecording(a.run_dir);
}

// A bench's own recording (--bench): a calibration location where the
// tracker found some ridge in fewer than min_ridge_samples frames cannot
// enter the fit; it is named in `skipped` and left out, as --volumes does
// (a recording file given with --recording is the user's and is refused
// instead). Throws RidgeRecordingError naming them when fewer than 4
// calibration locations remain.
void SkipUnfittableLocations(RidgeRecording& recording, int min_ridge_samples, const std::string& source,
                             nlohmann::json& skipped) {
  std::vector<LocationRecording> kept;
  for (std::size_t m = 0; m < recording.calibration.size(); ++m) {
    LocationRecording& r = recording.calibration[m];
    std::string problem;
    for (int i = 0; i < recording.ridges && problem.empty(); ++i) {
      int found = 0;
      for (const RidgeSample& f : r.samples) found += f.l.size() > i && std::isfinite(f.l(i)) ? 1 : 0;
      if (found < min_ridge_samples)
        problem = "ridge " + std::to_string(i) + " measured in " + std::to_string(found) + " of " +
                  std::to_string(r.samples.size()) + " frames (needs " + std::to_string(min_ridge_samples) + ")";
    }
    if (problem.empty()) {
      kept.push_back(std::move(r));
      continue;
    }
    char name[48];
    std::snprintf(name, sizeof name, "calibration-%02zu", m);  // as its file in <run>/locations
    skipped.push_back({{"location", name}, {"reason", Where(r.where) + ": " + problem}});
    Say("  " + std::string(name) + " " + Where(r.where) + ": SKIPPED, " + problem);
  }
  constexpr std::size_t kMinLocations = 4;  // 4 not in one plane of (x, z, phi) to interpolate
  if (kept.size() < kMinLocations)
    throw RidgeRecordingError(source + ": " + std::to_string(kept.size()) +
                              " usable calibration locations remain, the calibration needs at least " +
                              std::to_string(kMinLocations) + " spanning (x, z, phi)" + SkippedNote(skipped));
  recording.calibration = std::move(kept);
}

}  // namespace

int RunCalibrate(const CalibrateArgs& args, const CommonOptions& c, const fs::path& fixtures) {
  CalibrateArgs a = args;
  try {
    CheckOutputPaths({{"-o", a.output}}, c.force);
  } catch (const OutputPathError& e) {
    throw UsageError(e.what());
  }
  auto display = PrepareReport(c);
  if (!a.bench.empty()) a.recording = Acquire(a, c, fixtures).string();
  const std::string source = a.volumes.empty() ? a.recording : a.volumes;
  nlohmann::json skipped = nlohmann::json::array();
  RidgeRecording recording =
      a.volumes.empty() ? ReadRidgeRecording(a.recording)
                        : RecordingFromVolumes(a.volumes, a.shape, fixtures, a.fit.min_ridge_samples, skipped);
  if (!a.bench.empty()) SkipUnfittableLocations(recording, a.fit.min_ridge_samples, source, skipped);
  const MarkerShape nominal = NominalShape(a.shape, source, recording, fixtures);
  Say("recording " + source + ": " + std::to_string(recording.calibration.size()) + " calibration and " +
      std::to_string(recording.validation.size()) + " held-out locations, shape " + nominal.name());
  RequireUniqueSolution(nominal);  // MarkerDesignError names the angles
  Say("fitting the shape correction at each calibration location (cross-validated order 1.." +
      std::to_string(a.fit.max_order) + "; " + ShaftOffsetText(a.fit.shared_shaft_offset) + ")");
  std::optional<ShapeCalibration> fitted;
  try {
    fitted.emplace(ShapeCalibration::Fit(nominal, recording.calibration, a.fit));
  } catch (const ShapeCalibrationError& e) {
    throw ShapeCalibrationError("recording " + source + ": " + e.what() + SkippedNote(skipped));
  }
  const ShapeCalibration& cal = *fitted;
  for (std::size_t m = 0; m < cal.corrections().size(); ++m) {
    const LocationCorrection& l = cal.corrections()[m];
    Say("  location " + std::to_string(m) + " " + Where(l.where) + ": order " + std::to_string(l.order) + " (CV RMS " +
        Num(l.cv_rms, 4) + " mm), theta/t error orders " + std::to_string(l.theta_order) + "/" +
        std::to_string(l.t_order));
  }
  const CorrectionMethod method = CorrectionMethod(a.method);
  std::vector<HeldOutLocation> held_out;
  if (!recording.validation.empty()) {
    Say("solving the " + std::to_string(recording.validation.size()) + " held-out locations, nominal and corrected");
    held_out = EvaluateHeldOut(cal, recording.validation, method, a.fit.shared_shaft_offset);
    for (const bool inside : {true, false}) {
      const HeldOutSummary s = Summarise(held_out, inside);
      if (s.locations == 0) continue;
      Say(std::string("  ") + (inside ? "inside" : "outside") + " the calibrated region, " +
          std::to_string(s.locations) + " locations: RMS theta " + Num(s.theta_rms_nominal, 4) + " -> " +
          Num(s.theta_rms_corrected, 4) + " rad, RMS t " + Num(s.t_rms_nominal, 4) + " -> " +
          Num(s.t_rms_corrected, 4) + " mm (method " + std::to_string(a.method) + ")");
    }
    if (recording.ridge_noise_mm > 0) {
      const NoiseFloor floor = PredictedNoiseFloor(nominal, recording.ridge_noise_mm);
      Say("  noise floor (eqs. 20-21, ridge noise " + Num(recording.ridge_noise_mm, 3) + " mm): theta " +
          Num(floor.theta, 4) + " rad, t " + Num(floor.t, 4) + " mm");
    }
  }
  ProvenanceRequest req;
  req.tool = "cal-marker";
  req.operator_name = c.operator_name;
  if (a.volumes.empty()) {
    req.inputs.push_back(source);
  } else {
    for (const fs::path& folder : ListVolumeLocations(a.volumes)) req.inputs.push_back(folder / kVolumeManifestName);
  }
  req.fixture_ids = {nominal.name()};
  req.command_line = c.command_line;
  CalibrationDocument doc = ShapeCalibrationToDocument(cal, MakeProvenance(req));
  doc.results["method"] = a.method;
  doc.results["shared_shaft_offset"] = a.fit.shared_shaft_offset;
  if (!held_out.empty()) doc.results["held_out"] = HeldOutJson(held_out, method);
  if (!a.volumes.empty()) doc.results["volumes"] = {{"folder", a.volumes}, {"skipped", skipped}};
  if (!a.bench.empty()) doc.results["skipped_locations"] = skipped;
  const WriteResult w = WriteDocument(a.output, doc, {.force = c.force});
  Say("marker-shape: " + w.path.string());
  if (w.backup) Say("(the previous document is kept as " + w.backup->string() + ")");
  if (display && !WriteReportFolder(CalibrationReport(cal, recording, held_out, method, a.fit.shared_shaft_offset), c,
                                    "the document " + a.output + " is written"))
    return 3;
  return 0;
}

}  // namespace calbench::markerapp
