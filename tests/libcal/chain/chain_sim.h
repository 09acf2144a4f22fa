// Simulated robot-chain data with known truth for the chain tests: a
// UR5-like SimRobot (rigs/motion) moves the instrument through the image
// volume; the "tracker" sees the true marker pose in the image frame with
// the paper's noise (Table I, water tank) injected.
#pragma once

#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <vector>

#include "libcal/chain/robot_chain.h"
#include "rigs/motion/robot.h"

namespace calbench::chain::test {

// The paper's water-tank figures as 1-sigma noise: position in the image
// frame (mm), rotation about the marker's x (phi), y (psi), z (theta) (rad).
struct TrackerNoise {
  Eigen::Vector3d position{0.5, 0.6, 0.6};
  Eigen::Vector3d rotation{0.015, 0.012, 0.075};
};

struct ChainTruth {
  RigidTransform T_robot_image, T_wrist_marker;
  std::vector<RobotChainSample> samples;
  std::vector<Eigen::Vector3d> injected_position;  // image frame, per sample
  std::vector<Eigen::Vector3d> injected_rotation;  // marker frame (phi, psi, theta order x, y, z)
  std::vector<Eigen::Vector3d> true_marker_in_robot;  // per sample
};

inline rigs::DhChain Ur5() {
  constexpr double kPi = 3.14159265358979323846;
  return {{{0, kPi / 2, 89.159, 0},
           {-425, 0, 0, 0},
           {-392.25, 0, 0, 0},
           {0, kPi / 2, 109.15, 0},
           {0, -kPi / 2, 94.65, 0},
           {0, 0, 82.3, 0}}};
}

struct ChainSimOptions {
  int samples = 240;
  TrackerNoise noise;
  double repeatability = 0.05;  // robot, mm
  // Repeated visits for ISO 9283: `visits` commanded poses, `cycles` each,
  // appended after the trajectory (0: none).
  int visits = 0, cycles = 0;
  double wrist_swing = 0.5;  // rad, joints 4-6: +-29 deg, a hand-eye calibration's diversity
  bool wrist_roll_only = false;  // only joint 6 moves (rotation about one axis)
  // The volume tracker's error shape: each pose's noise scaled by
  // exp(scale_spread * N(0, 1)) (heteroscedastic, heavy-tailed overall),
  // and a repeated visit's cycles all carrying the visit's one error (the
  // same speckle at the same pose).
  double scale_spread = 0;
  bool visit_errors_repeat = false;
  unsigned seed = 7;
};

inline ChainTruth SimulateChain(const ChainSimOptions& o) {
  rigs::SimRobotConfig config;
  config.dh = Ur5();
  config.start << 0, -1.5, 1.5, -1.5, -1.5, 0;
  config.repeatability = o.repeatability;
  config.seed = o.seed;
  rigs::SimRobot robot("arm", config, std::make_shared<rigs::SimClock>());
  robot.configure();
  robot.activate();
  ChainTruth t;
  // The marker 150 mm beyond the wrist flange, rolled and tilted a little
  // (a machined mount: T_W_M is constant).
  t.T_wrist_marker = RigidTransform::FromRotationVector({0.05, -0.03, 0.4}, {3, -2, 150});
  // The probe placed so that the start pose's marker sits 70 mm deep in
  // the image, its shaft across the beam.
  robot.move_joints(config.start);
  const RigidTransform T_robot_marker0 = robot.T_base_wrist() * t.T_wrist_marker;
  const RigidTransform T_image_marker0 = RigidTransform::FromRotationVector({1.2, 0.3, 0.1}, {2, -1, 70});
  t.T_robot_image = T_robot_marker0 * T_image_marker0.inverse();
  std::mt19937 rng(o.seed);
  std::uniform_real_distribution<double> u(-1, 1);
  std::normal_distribution<double> g(0, 1);
  std::map<int, std::pair<Eigen::Vector3d, Eigen::Vector3d>> visit_error;
  const auto record = [&](int visit) {
    const RigidTransform T_robot_marker = robot.true_T_base_wrist() * t.T_wrist_marker;
    const RigidTransform T_image_marker = t.T_robot_image.inverse() * T_robot_marker;
    const double scale = std::exp(o.scale_spread * g(rng));
    Eigen::Vector3d dp(o.noise.position.x() * g(rng), o.noise.position.y() * g(rng), o.noise.position.z() * g(rng));
    Eigen::Vector3d dw(o.noise.rotation.x() * g(rng), o.noise.rotation.y() * g(rng), o.noise.rotation.z() * g(rng));
    dp *= scale, dw *= scale;
    if (o.visit_errors_repeat && visit >= 0) {
      const auto [it, fresh] = visit_error.emplace(visit, std::make_pair(dp, dw));
      if (!fresh) dp = it->second.first, dw = it->second.second;
    }
    RobotChainSample s;
    s.index = int(t.samples.size());
    s.time_s = 0.1 * s.index;
    s.T_robot_wrist = robot.T_base_wrist();
    s.T_image_marker = RigidTransform(T_image_marker.rotation() * ExpSO3(dw), T_image_marker.translation() + dp);
    s.visit = visit;
    t.samples.push_back(s);
    t.injected_position.push_back(dp);
    t.injected_rotation.push_back(dw);
    t.true_marker_in_robot.push_back(T_robot_marker.translation());
  };
  for (int i = 0; i < o.samples; ++i) {
    rigs::Joints q = config.start;
    if (o.wrist_roll_only) {
      for (int k = 0; k < 3; ++k) q[k] += 0.03 * u(rng);
      q[5] += 0.6 * u(rng);
    } else {
      for (int k = 0; k < 3; ++k) q[k] += 0.03 * u(rng);
      for (int k = 3; k < 6; ++k) q[k] += o.wrist_swing * u(rng);
    }
    robot.move_joints(q);
    record(-1);
  }
  std::vector<rigs::Joints> targets;
  for (int v = 0; v < o.visits; ++v) {
    rigs::Joints q = config.start;
    for (int k = 0; k < 6; ++k) q[k] += (k < 3 ? 0.03 : o.wrist_swing) * u(rng);
    targets.push_back(q);
  }
  for (int c = 0; c < o.cycles; ++c)
    for (int v = 0; v < o.visits; ++v) {
      robot.move_joints(targets[size_t(v)]);
      record(v);
    }
  return t;
}

}  // namespace calbench::chain::test
