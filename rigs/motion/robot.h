// Serial robot arms. Joint angles in radians, lengths in millimetres; the
// wrist pose is T_base_wrist (maps wrist-frame points into the base frame).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>

#include "libcal/geometry/rigid_transform.h"
#include "rigs/motion/clock.h"
#include "rigs/motion/device.h"

namespace calbench::rigs {

using Joints = Eigen::Matrix<double, 6, 1>;

// One link in standard (distal) Denavit-Hartenberg convention:
// T_{i-1}_i = RotZ(theta + theta_offset) TransZ(d) TransX(a) RotX(alpha).
struct DhLink {
  double a = 0, alpha = 0, d = 0, theta_offset = 0;
};
using DhChain = std::array<DhLink, 6>;

// Forward kinematics of a 6-link DH chain: T_base_wrist.
RigidTransform DhForwardKinematics(const DhChain& chain, const Joints& q);

// Damped-least-squares inverse kinematics from the seed q0. Returns nullopt
// if the target is not reached to 1e-6 mm / 1e-8 rad (unreachable or singular).
std::optional<Joints> DhInverseKinematics(const DhChain& chain, const RigidTransform& T_base_wrist,
                                          const Joints& q0);

class Robot : public Device {
 public:
  using Device::Device;
  // Encoder readings.
  virtual Joints joint_positions() const = 0;
  // Nominal kinematic model: T_base_wrist for joint angles q.
  virtual RigidTransform forward_kinematics(const Joints& q) const = 0;
  // Blocking moves; throw DeviceError before moving if inactive, outside the
  // joint limits or (Cartesian) unreachable.
  virtual void move_joints(const Joints& target) = 0;
  virtual void move_cartesian(const RigidTransform& T_base_wrist) = 0;
  // Wrist pose as the controller reports it: nominal model at the encoders.
  RigidTransform T_base_wrist() const { return forward_kinematics(joint_positions()); }
};

struct SimRobotConfig {
  DhChain dh;
  Joints joint_min = Joints::Constant(-3.1), joint_max = Joints::Constant(3.1);
  double max_joint_speed = 1.0;         // rad/s, sets simulated move time
  double encoder_noise = 0;             // rad, 1 sigma per reading
  Joints joint_offset_error = Joints::Zero();  // true = commanded + this (uncalibrated zero)
  double repeatability = 0.05;          // mm: each move lands within this ball of the ideal
  Joints start = Joints::Zero();
  bool absent = false;
  uint64_t seed = 1;
};

// 6-DOF arm twin. The true wrist pose uses joint-offset errors and a random
// per-move displacement bounded by the repeatability; encoders read the
// commanded angles plus noise (a real controller servoes them to the command).
class SimRobot final : public Robot {
 public:
  SimRobot(std::string name, SimRobotConfig config, std::shared_ptr<Clock> clock);
  Joints joint_positions() const override;
  RigidTransform forward_kinematics(const Joints& q) const override;
  void move_joints(const Joints& target) override;
  void move_cartesian(const RigidTransform& T_base_wrist) override;
  // Ground truth for tests and measurement twins.
  RigidTransform true_T_base_wrist() const;

 private:
  void on_configure() override;

  SimRobotConfig config_;
  std::shared_ptr<Clock> clock_;
  Joints q_;                          // commanded (servoed) joint angles
  Eigen::Vector3d displacement_ = Eigen::Vector3d::Zero();  // repeatability error of this move
  uint64_t moves_ = 0;
  mutable uint64_t reads_ = 0;
};

}  // namespace calbench::rigs
