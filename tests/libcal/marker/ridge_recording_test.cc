#include "libcal/marker/ridge_recording.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <random>
#include <unistd.h>

#include "libcal/io/document_error.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using ::testing::AllOf;
using ::testing::HasSubstr;

class RidgeRecordingTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("calbench-ridge-recording-" + std::to_string(::getpid()) + "-" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Two calibration locations and one validation location with awkward
  // doubles (no short decimal form) and undetected ridges.
  static RidgeRecording Example() {
    std::mt19937_64 rng(3);
    std::uniform_real_distribution<double> u(-10, 10);
    RidgeRecording r;
    r.shape_id = "stoll2012-example2";
    r.shape_fixture = "fixtures/markers/stoll2012-example2.json";
    r.ridges = 3;
    r.ridge_noise_mm = 0.1;
    r.provenance.tool = "test";
    r.provenance.utc_time = "2026-12-15T06:00:00Z";
    r.provenance.fixture_ids = {"stoll2012-example2"};
    const auto location = [&](double x, double z, double phi, int frames) {
      LocationRecording l{{x, z, phi}, {}};
      for (int k = 0; k < frames; ++k) {
        Eigen::VectorXd v(3);
        v << u(rng), u(rng), u(rng);
        if (k % 7 == 3) v(1) = std::numeric_limits<double>::quiet_NaN();
        l.samples.push_back({0.1 + k / 3.0, k % 2 ? 0 : u(rng) / 7, v});
      }
      return l;
    };
    r.calibration = {location(0, 50, 0.5235987755982988, 9), location(-15, 35, 1.0471975511965976, 5)};
    r.validation = {location(1.0 / 3, 40.7, 0.7, 4)};
    return r;
  }

  static void ExpectEqual(const RidgeRecording& a, const RidgeRecording& b) {
    EXPECT_EQ(a.shape_id, b.shape_id);
    EXPECT_EQ(a.shape_fixture, b.shape_fixture);
    EXPECT_EQ(a.ridges, b.ridges);
    EXPECT_EQ(a.ridge_noise_mm, b.ridge_noise_mm);
    EXPECT_EQ(a.provenance.tool, b.provenance.tool);
    EXPECT_EQ(a.provenance.fixture_ids, b.provenance.fixture_ids);
    for (auto [sa, sb] : {std::pair{&a.calibration, &b.calibration}, std::pair{&a.validation, &b.validation}}) {
      ASSERT_EQ(sa->size(), sb->size());
      for (std::size_t m = 0; m < sa->size(); ++m) {
        const LocationRecording &la = (*sa)[m], &lb = (*sb)[m];
        EXPECT_EQ(la.where.x, lb.where.x);
        EXPECT_EQ(la.where.z, lb.where.z);
        EXPECT_EQ(la.where.phi, lb.where.phi);
        ASSERT_EQ(la.samples.size(), lb.samples.size());
        for (std::size_t k = 0; k < la.samples.size(); ++k) {
          EXPECT_EQ(la.samples[k].theta, lb.samples[k].theta);
          EXPECT_EQ(la.samples[k].t, lb.samples[k].t);
          ASSERT_EQ(la.samples[k].l.size(), lb.samples[k].l.size());
          for (Eigen::Index i = 0; i < la.samples[k].l.size(); ++i) {
            const double va = la.samples[k].l(i), vb = lb.samples[k].l(i);
            EXPECT_TRUE(va == vb || (std::isnan(va) && std::isnan(vb))) << m << " " << k << " " << i;
          }
        }
      }
    }
  }

  fs::path Write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name) << text;
    return dir_ / name;
  }

  // The error reading `json` (Example()'s JSON edited) must contain every part.
  void ExpectJsonError(const nlohmann::json& json, const std::vector<std::string>& parts) const {
    const fs::path file = Write("bad.json", json.dump());
    try {
      ReadRidgeRecording(file);
      ADD_FAILURE() << "no error for " << parts.front();
    } catch (const DocumentError& e) {
      EXPECT_THAT(e.what(), HasSubstr(file.string()));
      for (const std::string& p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
    }
  }

  void ExpectCsvError(const std::string& text, const std::vector<std::string>& parts) const {
    try {
      ParseRidgeRecordingCsv(text, "lab.csv");
      ADD_FAILURE() << "no error for " << parts.front();
    } catch (const RidgeRecordingError& e) {
      EXPECT_THAT(e.what(), HasSubstr("lab.csv"));
      for (const std::string& p : parts) EXPECT_THAT(e.what(), HasSubstr(p));
    }
  }

  fs::path dir_;
};

TEST_F(RidgeRecordingTest, RoundTripIsExactIncludingUndetectedRidges) {
  const RidgeRecording r = Example();
  WriteRidgeRecording(dir_ / "r.json", r);
  ExpectEqual(ReadRidgeRecording(dir_ / "r.json"), r);
  // Undetected ridges are JSON null, and a frame is one line.
  std::ifstream in(dir_ / "r.json");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("null"));
  EXPECT_THAT(text, HasSubstr("\"format\": \"calbench-ridge-recording\""));
}

TEST_F(RidgeRecordingTest, AnExistingFileIsKeptUnlessForcedAndThenBackedUp) {
  const RidgeRecording r = Example();
  WriteRidgeRecording(dir_ / "r.json", r);
  EXPECT_THROW(WriteRidgeRecording(dir_ / "r.json", r), FileExistsError);
  const WriteResult w = WriteRidgeRecording(dir_ / "r.json", r, {.force = true});
  ASSERT_TRUE(w.backup.has_value());
  EXPECT_TRUE(fs::exists(*w.backup));
}

TEST_F(RidgeRecordingTest, AFrameOfTheWrongSizeIsNeverWritten) {
  RidgeRecording r = Example();
  r.calibration[1].samples[2].l.conservativeResize(2);
  EXPECT_THROW(WriteRidgeRecording(dir_ / "r.json", r), std::invalid_argument);
  EXPECT_FALSE(fs::exists(dir_ / "r.json"));
}

TEST_F(RidgeRecordingTest, CorruptOrMissingFieldsNameTheFileThePlaceAndWhatToFix) {
  const nlohmann::json good = RidgeRecordingToJson(Example());
  nlohmann::json j = good;
  j["calibration"][1]["frames"][2] = {0.1, 0, 1.0, 2.0};
  ExpectJsonError(j, {"/calibration/1/frames/2", "calibration location 1, frame 2", "expected [theta, t, l_1 .. l_3]",
                      "marker/ridges is 3"});
  j = good;
  j["validation"][0].erase("phi");
  ExpectJsonError(j, {"/validation/0", "phi"});
  j = good;
  j["calibration"][0]["frames"][4][3] = "x";
  ExpectJsonError(j, {"/calibration/0/frames/4/3", "number"});
  j = good;
  j["units"]["angle"] = "deg";
  ExpectJsonError(j, {"/units/angle", "convert the file's angles to rad"});
  j = good;
  j["version"] = 2;
  ExpectJsonError(j, {"/version", "not supported"});
  j = good;
  j["calibration"][1]["frames"] = nlohmann::json::array();
  ExpectJsonError(j, {"/calibration/1/frames", "calibration location 1 has no frames"});
  j = good;
  j["marker"]["ridges"] = 1;
  ExpectJsonError(j, {"/marker/ridges", "ridge count"});
  j = good;
  j.erase("provenance");
  ExpectJsonError(j, {"provenance"});
  // Truncated JSON.
  const std::string text = good.dump();
  const fs::path cut = Write("cut.json", text.substr(0, text.size() / 2));
  try {
    ReadRidgeRecording(cut);
    ADD_FAILURE() << "no error for a truncated file";
  } catch (const DocumentError& e) {
    EXPECT_THAT(e.what(), HasSubstr(cut.string()));
  }
}

TEST_F(RidgeRecordingTest, CsvOfAnotherLabIsGroupedByLocationInDegreesConverted) {
  const fs::path file = Write("lab.csv",
                              "# exported by another lab\n"
                              "# shape: stoll2012-example2\n"
                              "# ridge_noise_mm: 0.12\n"
                              "Location,x_mm,z_mm,phi_deg,theta_rad,t_mm,l1,l2,l3\n"
                              "A,0,50,30,0.01,0,1.5,2.5,3.5\n"
                              "B,-15,35,60,0.02,0.5,1.25,,3.0\n"
                              "\n"
                              "A,0,50,30,0.03,0,1.75,nan,3.75\n");
  const RidgeRecording r = ReadRidgeRecording(file);
  EXPECT_EQ(r.shape_id, "stoll2012-example2");
  EXPECT_EQ(r.ridge_noise_mm, 0.12);
  EXPECT_EQ(r.ridges, 3);
  EXPECT_TRUE(r.validation.empty());
  ASSERT_EQ(r.calibration.size(), 2u);  // in the order first seen
  EXPECT_EQ(r.calibration[0].samples.size(), 2u);
  EXPECT_DOUBLE_EQ(r.calibration[0].where.phi, M_PI / 6);
  EXPECT_EQ(r.calibration[0].samples[1].theta, 0.03);
  EXPECT_EQ(r.calibration[0].samples[1].l(2), 3.75);
  EXPECT_TRUE(std::isnan(r.calibration[0].samples[1].l(1)));
  EXPECT_EQ(r.calibration[1].where.x, -15);
  EXPECT_EQ(r.calibration[1].samples[0].t, 0.5);
  EXPECT_TRUE(std::isnan(r.calibration[1].samples[0].l(1)));
}

TEST_F(RidgeRecordingTest, CsvErrorsNameTheLineAndWhatToFix) {
  const std::string header = "location,x_mm,z_mm,phi_deg,theta_rad,t_mm,l1,l2,l3\n";
  ExpectCsvError("location,x,z,phi,theta,t,l1,l2\n", {"line 1", "column 2 is \"x\", expected \"x_mm\""});
  ExpectCsvError(header + "A,0,50,30,0.1,0,1,2\n", {"line 2", "8 fields; the column names give 9"});
  ExpectCsvError(header + "A,0,50,30,0.1,0,1,2,3\nA,1,50,30,0.2,0,1,2,3\n",
                 {"line 3", "location A has x, z, phi different from its first row (line 2)"});
  ExpectCsvError(header + "A,0,50,30,abc,0,1,2,3\n", {"line 2", "theta_rad: expected a number, got \"abc\""});
  ExpectCsvError(header, {"no frames"});
  ExpectCsvError("# only comments\n", {"no column names"});
}

}  // namespace
}  // namespace calbench
